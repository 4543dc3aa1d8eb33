#pragma once

// Runs a program of ours as a real process for the integration tests: no shell in between,
// stdout and stderr captured to files (so a chatty child never blocks on a full pipe while the
// test is busy elsewhere), signals, bounded waits, and killed when the test ends early so that
// nothing outlives it.

#include <signal.h>
#include <sys/types.h>

#include <chrono>
#include <optional>
#include <string>
#include <vector>

namespace maghead::test {

class ChildProcess {
public:
    struct Options {
        std::string cwd;                       ///< working directory; empty: the test's
        std::vector<std::string> environment;  ///< extra "NAME=value" entries
        std::string stdin_path;                ///< the child's stdin; empty: /dev/null
    };

    /// Starts argv[0] (a path) with the rest of argv as its arguments.
    explicit ChildProcess(std::vector<std::string> argv, Options options = {});
    /// The same with the program apart from its arguments.
    ChildProcess(const std::string& program, const std::vector<std::string>& args);
    ~ChildProcess();
    ChildProcess(const ChildProcess&) = delete;
    ChildProcess& operator=(const ChildProcess&) = delete;

    pid_t pid() const { return pid_; }
    void sendSignal(int signal_number) const;
    /// Waits at most `timeout` for the exit; the exit code (128 + signal if killed), or nothing.
    std::optional<int> waitExit(std::chrono::milliseconds timeout);
    bool running();
    /// Waits (bounded) until stdout or stderr contains `needle`; false if it exits or times out first.
    bool waitForOutput(const std::string& needle, std::chrono::milliseconds timeout);

    std::string out() const;  ///< everything written to stdout so far
    std::string err() const;  ///< everything written to stderr so far
    std::string transcript() const { return "--- stdout:\n" + out() + "--- stderr:\n" + err(); }

private:
    pid_t pid_ = -1;
    std::optional<int> exit_code_;
    std::string stdout_path_;
    std::string stderr_path_;
};

/// Waits (bounded) until `path` exists, e.g. the pty link a simulator creates; false if it does not.
bool waitForPath(const std::string& path, std::chrono::milliseconds timeout = std::chrono::seconds(2));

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
RunResult runToEnd(std::vector<std::string> argv, ChildProcess::Options options,
                   std::chrono::milliseconds timeout = std::chrono::seconds(30));

/// A fresh, empty folder for one test's files, removed with everything in it at the end.
struct TestDirectory {
    explicit TestDirectory(const std::string& name);
    ~TestDirectory();
    TestDirectory(const TestDirectory&) = delete;
    TestDirectory& operator=(const TestDirectory&) = delete;
    std::string path;
};

}  // namespace maghead::test
