// maghead-regress: the regression suite's driver. Runs each case (test/regress/cases) and
// compares what it produces with the expected files beside the case, or rewrites them (--update).
// Exit status: 0 all passed (or updated), 1 a case failed, 2 bad options.

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "command_line.hpp"
#include "compare.hpp"
#include "regress_case.hpp"

namespace fs = std::filesystem;
using namespace maghead::regress;

namespace {

const char* kUsage = R"(usage: maghead-regress [--update] [--cases DIR] [--work DIR] [CASE ...]

Runs the regression cases and compares their outputs with the expected files beside them:
NAME.dump.jsonl (maghead-dump's JSON lines) and NAME.offline.txt (a summary of maghead-offline's
output). CASE is a case's file or name; without any, every case of the cases folder.
  --update      rewrite the expected files from this build instead (make regress-update)
  --cases DIR   the cases folder (default: test/regress/cases of the source tree)
  --work DIR    where each case's programs run and what they wrote is kept (default: build/regress)
)";

std::string readText(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    std::ostringstream text;
    text << in.rdbuf();
    return text.str();
}

void writeText(const std::string& path, const std::string& text) {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out << text;
    if (!out.flush()) throw CaseError("cannot write " + path);
}

std::string relative(const std::string& path) {
    const std::string source = std::string(MAGHEAD_SOURCE_DIR) + "/";
    return path.rfind(source, 0) == 0 ? path.substr(source.size()) : path;
}

struct Expectation {
    const char* suffix;
    const std::optional<std::string>* got;
    std::vector<Difference> (*compare)(const std::string&, const std::string&);
};

/// Checks (or, updating, writes) one case's expected files; returns whether it passed.
bool checkCase(const std::string& spec_path, const std::string& work_root, bool update, int& files_written) {
    const auto start = std::chrono::steady_clock::now();
    const Case c = loadCase(spec_path, MAGHEAD_SOURCE_DIR);
    const std::string work_dir = work_root + "/" + c.name;
    const CaseOutput output = runCase(c, work_dir, MAGHEAD_SOURCE_DIR);
    const fs::path folder = fs::path(spec_path).parent_path();
    bool passed = true;
    std::string report;
    for (const Expectation& e : {Expectation{".dump.jsonl", &output.dump, compareJsonLines},
                                 Expectation{".offline.txt", &output.offline, compareSummaries}}) {
        const std::string expected_path = (folder / (c.name + e.suffix)).string();
        const std::string got_path = work_dir + "/" + c.name + e.suffix;
        const bool exists = fs::exists(expected_path);
        if (!e.got->has_value()) {
            if (!exists) continue;
            if (update) {
                fs::remove(expected_path);
                ++files_written;
                report += "  removed " + relative(expected_path) + " (the case no longer makes it)\n";
            } else {
                passed = false;
                report += "  " + relative(expected_path) + " is there but the case no longer makes it: " +
                          "run `make regress-update` to remove it\n";
            }
            continue;
        }
        writeText(got_path, **e.got);
        if (update) {
            if (exists && readText(expected_path) == **e.got) continue;
            writeText(expected_path, **e.got);
            ++files_written;
            report += std::string("  ") + (exists ? "rewrote " : "wrote ") + relative(expected_path) + "\n";
        } else if (!exists) {
            passed = false;
            report += "  no expected file " + relative(expected_path) +
                      " yet: run `make regress-update` to write it from this build, read it, and commit it "
                      "saying why\n";
        } else if (const auto differences = e.compare(readText(expected_path), **e.got);
                   !differences.empty()) {
            passed = false;
            report += formatDiff(c.name, relative(expected_path), relative(got_path), differences);
        }
    }
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    char line[256];
    std::snprintf(line, sizeof line, "%-4s %s (%.1f s)\n", update ? "done" : (passed ? "ok" : "FAIL"),
                  c.name.c_str(), seconds);
    std::cout << line << report << std::flush;
    return passed;
}

}  // namespace

int main(int argc, char** argv) {
    bool update = false;
    std::string cases_dir = std::string(MAGHEAD_SOURCE_DIR) + "/test/regress/cases";
    std::string work_root = MAGHEAD_REGRESS_WORK_DIR;
    std::vector<std::string> names;
    bool help = false;
    maghead::settings::CommandLine options;
    options.flag("--update", &update);
    options.text("--cases", &cases_dir);
    options.text("--work", &work_root);
    options.flag("--help", &help);
    options.positional(&names);
    if (!options.parse(argc, argv)) {
        std::cerr << "maghead-regress: " << options.error() << "\n" << kUsage;
        return 2;
    }
    if (help) {
        std::cout << kUsage;
        return 0;
    }
    std::vector<std::string> specs;
    try {
        if (names.empty()) specs = findCaseFiles(cases_dir);
        for (const std::string& name : names) {
            if (fs::is_regular_file(name)) {
                specs.push_back(fs::absolute(name).string());
                continue;
            }
            bool found = false;
            for (const std::string& spec : findCaseFiles(cases_dir))
                if (const std::string file = fs::path(spec).filename().string();
                    file == name || file.rfind(name + ".", 0) == 0) {
                    specs.push_back(spec);
                    found = true;
                }
            if (!found) throw CaseError("no case " + name + " in " + cases_dir);
        }
    } catch (const std::exception& error) {
        std::cerr << "maghead-regress: " << error.what() << "\n";
        return 2;
    }
    if (specs.empty()) {
        std::cerr << "maghead-regress: no cases in " << cases_dir << "\n";
        return 2;
    }
    int passed = 0, failed = 0, files_written = 0;
    for (const std::string& spec : specs) {
        bool ok = false;
        try {
            ok = checkCase(spec, work_root, update, files_written);
        } catch (const std::exception& error) {
            std::cout << "FAIL " << fs::path(spec).filename().string() << ": " << error.what() << "\n";
        }
        ++(ok ? passed : failed);
    }
    if (update)
        std::cout << "maghead-regress: " << files_written << " expected files written or removed, " << passed
                  << " cases run, " << failed << " failed\n";
    else
        std::cout << "maghead-regress: " << passed << " passed, " << failed << " failed\n";
    return failed == 0 ? 0 : 1;
}
