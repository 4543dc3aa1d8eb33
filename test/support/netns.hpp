#pragma once

// For a benchmark that runs real processes over LCM: run this program again inside
// test/netns-run's private network namespace, so that multicast stays on loopback.

#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <vector>

namespace maghead::test {

/// Returns when already inside the namespace; otherwise replaces this process (or returns false
/// when that failed).
inline bool runInPrivateNetns(int argc, char** argv, const char* netns_run) {
    if (std::getenv("MAGHEAD_IN_NETNS")) return true;
    std::vector<char*> args{const_cast<char*>(netns_run)};
    for (int i = 0; i < argc; ++i) args.push_back(argv[i]);
    args.push_back(nullptr);
    ::execv(netns_run, args.data());
    std::perror("netns-run");
    return false;
}

}  // namespace maghead::test
