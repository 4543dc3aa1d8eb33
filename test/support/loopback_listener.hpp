#pragma once

// A TCP listener on 127.0.0.1 at a port the kernel picks: the far end of a tcp:// device in tests.

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

namespace maghead::test {

struct LoopbackListener {
    /// `backlog` as listen() takes it; fd is -1 when the socket could not be set up.
    explicit LoopbackListener(int backlog) {
        fd = ::socket(AF_INET, SOCK_STREAM, 0);
        sockaddr_in address{};
        address.sin_family = AF_INET;
        address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
        socklen_t length = sizeof address;
        if (fd < 0 || ::bind(fd, reinterpret_cast<sockaddr*>(&address), sizeof address) != 0 ||
            ::getsockname(fd, reinterpret_cast<sockaddr*>(&address), &length) != 0 ||
            ::listen(fd, backlog) != 0) {
            close();
            return;
        }
        port = ntohs(address.sin_port);
    }
    ~LoopbackListener() { close(); }
    LoopbackListener(const LoopbackListener&) = delete;
    LoopbackListener& operator=(const LoopbackListener&) = delete;
    void close() {
        if (fd >= 0) ::close(fd);
        fd = -1;
    }
    int fd = -1;
    int port = 0;
};

}  // namespace maghead::test
