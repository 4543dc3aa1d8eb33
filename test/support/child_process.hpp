#pragma once

// Runs a program of ours as a real process for integration tests: arguments, stdout and stderr
// captured to files, signals, and a bounded wait. No shell in between.

#include <signal.h>
#include <sys/types.h>

#include <chrono>
#include <optional>
#include <string>
#include <vector>

namespace maghead::test {

class ChildProcess {
public:
    /// Starts `program` (a path) with `args`; stdout and stderr go to temporary files.
    ChildProcess(const std::string& program, const std::vector<std::string>& args);
    ~ChildProcess();  ///< kills the process if it still runs
    ChildProcess(const ChildProcess&) = delete;
    ChildProcess& operator=(const ChildProcess&) = delete;

    pid_t pid() const { return pid_; }
    void signal(int signal_number) const;
    /// Waits at most `timeout` for the exit; the exit code (128 + signal if killed), or nothing.
    std::optional<int> wait(std::chrono::milliseconds timeout);
    bool running();

    std::string stdoutText() const;
    std::string stderrText() const;

private:
    pid_t pid_ = -1;
    std::optional<int> exit_code_;
    std::string stdout_path_;
    std::string stderr_path_;
};

/// The path of a program in build/bin.
std::string binPath(const std::string& name);

/// Runs a program to its end (bounded by timeout) and returns its exit code and output.
struct RunResult {
    std::optional<int> exit_code;
    std::string out;
    std::string err;
};
RunResult runToEnd(const std::string& program, const std::vector<std::string>& args,
                   std::chrono::milliseconds timeout = std::chrono::seconds(30));

/// A fresh, empty temporary folder for one test.
std::string freshTempDir(const std::string& name);

}  // namespace maghead::test
