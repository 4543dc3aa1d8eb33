#include "child_process.hpp"

#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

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
int counter = 0;
}  // namespace

ChildProcess::ChildProcess(const std::string& program, const std::vector<std::string>& args) {
    const std::string base = std::filesystem::temp_directory_path() /
                             ("maghead-child-" + std::to_string(::getpid()) + "-" + std::to_string(counter++));
    stdout_path_ = base + ".out";
    stderr_path_ = base + ".err";
    std::vector<std::string> argv_storage{program};
    argv_storage.insert(argv_storage.end(), args.begin(), args.end());
    std::vector<char*> argv;
    for (auto& arg : argv_storage) argv.push_back(arg.data());
    argv.push_back(nullptr);

    pid_ = ::fork();
    if (pid_ < 0) throw std::runtime_error("fork failed");
    if (pid_ == 0) {
        const int out = ::open(stdout_path_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
        const int err = ::open(stderr_path_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
        const int null = ::open("/dev/null", O_RDONLY);
        ::dup2(null, 0);
        ::dup2(out, 1);
        ::dup2(err, 2);
        // The test runner may block signals; the child starts with the defaults.
        sigset_t none;
        sigemptyset(&none);
        ::sigprocmask(SIG_SETMASK, &none, nullptr);
        ::execv(program.c_str(), argv.data());
        ::_exit(127);
    }
}

ChildProcess::~ChildProcess() {
    if (running()) {
        ::kill(pid_, SIGKILL);
        wait(std::chrono::seconds(5));
    }
    std::filesystem::remove(stdout_path_);
    std::filesystem::remove(stderr_path_);
}

void ChildProcess::signal(int signal_number) const { ::kill(pid_, signal_number); }

std::optional<int> ChildProcess::wait(std::chrono::milliseconds timeout) {
    const auto until = std::chrono::steady_clock::now() + timeout;
    while (!exit_code_) {
        int status = 0;
        const pid_t done = ::waitpid(pid_, &status, WNOHANG);
        if (done == pid_) {
            exit_code_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
            break;
        }
        if (std::chrono::steady_clock::now() >= until) break;
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    return exit_code_;
}

bool ChildProcess::running() { return !wait(std::chrono::milliseconds(0)).has_value(); }

std::string ChildProcess::stdoutText() const { return readFile(stdout_path_); }
std::string ChildProcess::stderrText() const { return readFile(stderr_path_); }

std::string binPath(const std::string& name) { return std::string(MAGHEAD_BIN_DIR) + "/" + name; }

RunResult runToEnd(const std::string& program, const std::vector<std::string>& args,
                   std::chrono::milliseconds timeout) {
    ChildProcess child(program, args);
    RunResult result;
    result.exit_code = child.wait(timeout);
    result.out = child.stdoutText();
    result.err = child.stderrText();
    return result;
}

std::string freshTempDir(const std::string& name) {
    const auto folder = std::filesystem::temp_directory_path() /
                        ("maghead-" + name + "-" + std::to_string(::getpid()) + "-" + std::to_string(counter++));
    std::filesystem::remove_all(folder);
    std::filesystem::create_directories(folder);
    return folder.string();
}

}  // namespace maghead::test
