#include "child_process.hpp"

#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <thread>

namespace maghead::test {
namespace {

std::string readFile(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    std::stringstream text;
    text << in.rdbuf();
    return text.str();
}

std::string uniqueTempPath(const std::string& stem) {
    static int counter = 0;
    return (std::filesystem::temp_directory_path() /
            ("maghead-" + stem + "-" + std::to_string(::getpid()) + "-" + std::to_string(counter++)))
        .string();
}

std::vector<std::string> joined(const std::string& program, const std::vector<std::string>& args) {
    std::vector<std::string> argv{program};
    argv.insert(argv.end(), args.begin(), args.end());
    return argv;
}

}  // namespace

ChildProcess::ChildProcess(std::vector<std::string> argv, Options options) {
    if (argv.empty()) throw std::invalid_argument("ChildProcess: no program");
    const std::string base = uniqueTempPath("child");
    stdout_path_ = base + ".out";
    stderr_path_ = base + ".err";
    std::vector<char*> arg_pointers;
    for (auto& arg : argv) arg_pointers.push_back(arg.data());
    arg_pointers.push_back(nullptr);

    pid_ = ::fork();
    if (pid_ < 0) throw std::runtime_error("fork failed");
    if (pid_ == 0) {
        const int out = ::open(stdout_path_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
        const int err = ::open(stderr_path_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
        const int in =
            ::open(options.stdin_path.empty() ? "/dev/null" : options.stdin_path.c_str(), O_RDONLY);
        ::dup2(in, 0);
        ::dup2(out, 1);
        ::dup2(err, 2);
        // The test runner may block signals; the child starts with the defaults.
        sigset_t none;
        sigemptyset(&none);
        ::sigprocmask(SIG_SETMASK, &none, nullptr);
        // Nothing of the test's but stdio: an inherited socket (the test's own LCM receive
        // socket, a listener) would be the child's too.
        ::close_range(3, ~0U, 0);
        if (!options.cwd.empty() && ::chdir(options.cwd.c_str()) != 0) ::_exit(126);
        for (std::string& variable : options.environment) ::putenv(variable.data());
        ::execv(arg_pointers[0], arg_pointers.data());
        ::_exit(127);
    }
}

ChildProcess::ChildProcess(const std::string& program, const std::vector<std::string>& args)
    : ChildProcess(joined(program, args)) {}

ChildProcess::~ChildProcess() {
    if (running()) {
        ::kill(pid_, SIGKILL);
        waitExit(std::chrono::seconds(5));
    }
    std::error_code ignored;
    std::filesystem::remove(stdout_path_, ignored);
    std::filesystem::remove(stderr_path_, ignored);
}

void ChildProcess::sendSignal(int signal_number) const {
    ::kill(pid_, signal_number);
}

std::optional<int> ChildProcess::waitExit(std::chrono::milliseconds timeout) {
    const auto until = std::chrono::steady_clock::now() + timeout;
    while (!exit_code_) {
        int status = 0;
        if (::waitpid(pid_, &status, WNOHANG) == pid_) {
            exit_code_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
            break;
        }
        if (std::chrono::steady_clock::now() >= until) break;
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    return exit_code_;
}

bool ChildProcess::running() {
    return !waitExit(std::chrono::milliseconds(0)).has_value();
}

bool ChildProcess::waitForOutput(const std::string& needle, std::chrono::milliseconds timeout) {
    const auto until = std::chrono::steady_clock::now() + timeout;
    while (true) {
        if (out().find(needle) != std::string::npos || err().find(needle) != std::string::npos) return true;
        if (!running() || std::chrono::steady_clock::now() >= until) return false;
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
}

std::string ChildProcess::out() const {
    return readFile(stdout_path_);
}
std::string ChildProcess::err() const {
    return readFile(stderr_path_);
}

bool waitForPath(const std::string& path, std::chrono::milliseconds timeout) {
    const auto until = std::chrono::steady_clock::now() + timeout;
    while (!std::filesystem::exists(path)) {
        if (std::chrono::steady_clock::now() >= until) return false;
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return true;
}

std::string binPath(const std::string& name) {
    return std::string(MAGHEAD_BIN_DIR) + "/" + name;
}

RunResult runToEnd(const std::string& program, const std::vector<std::string>& args,
                   std::chrono::milliseconds timeout) {
    return runToEnd(joined(program, args), {}, timeout);
}

RunResult runToEnd(std::vector<std::string> argv, ChildProcess::Options options,
                   std::chrono::milliseconds timeout) {
    ChildProcess child(std::move(argv), std::move(options));
    RunResult result;
    result.exit_code = child.waitExit(timeout);
    result.out = child.out();
    result.err = child.err();
    return result;
}

TestDirectory::TestDirectory(const std::string& name) : path(uniqueTempPath(name)) {
    std::filesystem::remove_all(path);
    std::filesystem::create_directories(path);
}

TestDirectory::~TestDirectory() {
    std::error_code ignored;
    std::filesystem::remove_all(path, ignored);
}

}  // namespace maghead::test
