#pragma once
// A tool under test as a real process: its stdout and stderr captured, waits bounded, and killed
// when the test ends early so that nothing outlives it.
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <optional>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace maghead::test {

class ChildProcess {
public:
    using Clock = std::chrono::steady_clock;

    /// Starts argv[0] (a path) with the arguments; cwd and extra environment ("NAME=value") optional.
    explicit ChildProcess(std::vector<std::string> argv, std::string cwd = {},
                          std::vector<std::string> environment = {}) {
        int out_pipe[2], err_pipe[2];
        if (pipe2(out_pipe, O_CLOEXEC) != 0 || pipe2(err_pipe, O_CLOEXEC) != 0) {
            throw std::runtime_error("pipe2 failed");
        }
        pid_ = fork();
        if (pid_ < 0) throw std::runtime_error("fork failed");
        if (pid_ == 0) {
            dup2(out_pipe[1], STDOUT_FILENO);
            dup2(err_pipe[1], STDERR_FILENO);
            if (!cwd.empty() && chdir(cwd.c_str()) != 0) _exit(126);
            for (std::string& variable : environment) putenv(variable.data());
            std::vector<char*> args;
            for (std::string& arg : argv) args.push_back(arg.data());
            args.push_back(nullptr);
            execv(args[0], args.data());
            _exit(127);
        }
        close(out_pipe[1]);
        close(err_pipe[1]);
        out_fd_ = out_pipe[0];
        err_fd_ = err_pipe[0];
        fcntl(out_fd_, F_SETFL, O_NONBLOCK);
        fcntl(err_fd_, F_SETFL, O_NONBLOCK);
    }

    ~ChildProcess() {
        if (!exit_code_) {
            kill(pid_, SIGKILL);
            int status = 0;
            waitpid(pid_, &status, 0);
        }
        if (out_fd_ >= 0) close(out_fd_);
        if (err_fd_ >= 0) close(err_fd_);
    }
    ChildProcess(const ChildProcess&) = delete;
    ChildProcess& operator=(const ChildProcess&) = delete;

    /// Reads what the process wrote, waiting up to timeout for something.
    void pump(std::chrono::milliseconds timeout) {
        pollfd fds[2] = {{out_fd_, POLLIN, 0}, {err_fd_, POLLIN, 0}};
        if (poll(fds, 2, static_cast<int>(timeout.count())) <= 0) return;
        readAvailable(out_fd_, out_);
        readAvailable(err_fd_, err_);
    }

    /// Waits (bounded) until stdout or stderr contains needle; true when it does.
    bool waitForOutput(const std::string& needle, std::chrono::milliseconds timeout) {
        const auto deadline = Clock::now() + timeout;
        while (out_.find(needle) == std::string::npos && err_.find(needle) == std::string::npos) {
            if (Clock::now() >= deadline || exit_code_) return false;
            pump(std::chrono::milliseconds(10));
            reap();
        }
        return true;
    }

    /// The exit code (128 + signal when killed by one), or nothing if it still runs after timeout.
    std::optional<int> waitExit(std::chrono::milliseconds timeout) {
        const auto deadline = Clock::now() + timeout;
        while (!reap()) {
            if (Clock::now() >= deadline) return std::nullopt;
            pump(std::chrono::milliseconds(10));
        }
        // Everything it wrote before exiting is in the pipes: read to the end.
        for (int i = 0; i < 100 && (readAvailable(out_fd_, out_) | readAvailable(err_fd_, err_)); ++i) {
        }
        return exit_code_;
    }

    void sendSignal(int signal_number) { kill(pid_, signal_number); }
    const std::string& out() const { return out_; }
    const std::string& err() const { return err_; }
    /// Both streams, for failure messages.
    std::string transcript() const { return "--- stdout:\n" + out_ + "--- stderr:\n" + err_; }

private:
    static bool readAvailable(int fd, std::string& into) {
        bool any = false;
        char buffer[4096];
        while (true) {
            const ssize_t n = read(fd, buffer, sizeof buffer);
            if (n <= 0) return any;
            into.append(buffer, static_cast<std::size_t>(n));
            any = true;
        }
    }

    bool reap() {
        if (exit_code_) return true;
        int status = 0;
        if (waitpid(pid_, &status, WNOHANG) != pid_) return false;
        exit_code_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
        return true;
    }

    pid_t pid_ = -1;
    int out_fd_ = -1, err_fd_ = -1;
    std::string out_, err_;
    std::optional<int> exit_code_;
};

/// A fresh, empty directory for one test's files, removed with everything in it at the end.
struct TestDirectory {
    explicit TestDirectory(const std::string& name) : path("/tmp/maghead-" + name + "-XXXXXX") {
        if (!mkdtemp(path.data())) throw std::runtime_error("mkdtemp failed");
    }
    ~TestDirectory() {
        std::error_code ignored;
        std::filesystem::remove_all(path, ignored);
    }
    TestDirectory(const TestDirectory&) = delete;
    TestDirectory& operator=(const TestDirectory&) = delete;
    std::string path;
};

}  // namespace maghead::test
