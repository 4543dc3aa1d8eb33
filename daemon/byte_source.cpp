#include "byte_source.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <libserialport.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>

#include "user_file.hpp"

namespace maghead::daemon {
namespace {

std::string systemError(const std::string& what) {
    return what + ": " + std::strerror(errno);
}

// Common to every transport that ends in a file descriptor: poll, read, write.
class FdSource : public ByteSource {
public:
    ~FdSource() override { closeFd(); }
    void close() override { closeFd(); }

    ReadOutcome read(std::span<std::uint8_t> buffer, int timeout_ms) override {
        if (fd_ < 0) return {ReadOutcome::Kind::gone, 0};
        pollfd request{fd_, POLLIN, 0};
        const int ready = ::poll(&request, 1, timeout_ms);
        if (ready < 0) {
            if (errno == EINTR) return {ReadOutcome::Kind::timeout, 0};
            last_error_ = systemError("poll");
            return {ReadOutcome::Kind::gone, 0};
        }
        if (ready == 0) return {ReadOutcome::Kind::timeout, 0};
        const ssize_t n = ::read(fd_, buffer.data(), buffer.size());
        if (n > 0) return {ReadOutcome::Kind::data, static_cast<std::size_t>(n)};
        if (n < 0 && (errno == EAGAIN || errno == EINTR)) return {ReadOutcome::Kind::timeout, 0};
        // Readable yet zero bytes (or EIO on a pty whose other side closed): the device is gone,
        // as gpsd reads it. The caller closes, backs off and reopens; it never spins here.
        last_error_ = n == 0 ? std::string("end of stream") : systemError("read");
        return {endOfStreamKind(), 0};
    }

    bool write(std::span<const std::uint8_t> bytes) override {
        std::size_t written = 0;
        while (written < bytes.size()) {
            const ssize_t n = ::write(fd_, bytes.data() + written, bytes.size() - written);
            if (n < 0 && (errno == EINTR || errno == EAGAIN)) {
                pollfd request{fd_, POLLOUT, 0};
                if (::poll(&request, 1, 100) <= 0) break;
                continue;
            }
            if (n <= 0) {
                last_error_ = systemError("write");
                return false;
            }
            written += static_cast<std::size_t>(n);
        }
        return written == bytes.size();
    }

protected:
    virtual ReadOutcome::Kind endOfStreamKind() const { return ReadOutcome::Kind::gone; }
    void closeFd() {
        if (fd_ >= 0) ::close(fd_);
        fd_ = -1;
    }
    int fd_ = -1;
};

speed_t termiosSpeed(int baud) {
    switch (baud) {
        case 9600:
            return B9600;
        case 19200:
            return B19200;
        case 38400:
            return B38400;
        case 57600:
            return B57600;
        case 115200:
            return B115200;
        case 230400:
            return B230400;
        case 460800:
            return B460800;
        case 921600:
            return B921600;
        case 2000000:
            return B2000000;
        case 4000000:
            return B4000000;
        default:
            return B0;
    }
}

// Any tty through termios: raw 8N1, no flow control. Ptys ignore the speed.
class TtySource final : public FdSource {
public:
    TtySource(std::string path, int baud) : path_(std::move(path)), baud_(baud) {}
    std::string open() override {
        closeFd();
        fd_ = ::open(path_.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
        if (fd_ < 0) return systemError("cannot open " + path_);
        termios settings{};
        if (::tcgetattr(fd_, &settings) != 0) {
            const std::string error = systemError(path_ + " is not a tty");
            closeFd();
            return error;
        }
        ::cfmakeraw(&settings);
        settings.c_cflag |= CLOCAL | CREAD;
        settings.c_cflag &= ~static_cast<tcflag_t>(CSTOPB | CRTSCTS);
        settings.c_cc[VMIN] = 0;
        settings.c_cc[VTIME] = 0;
        const speed_t speed = termiosSpeed(baud_);
        if (speed != B0) {
            ::cfsetispeed(&settings, speed);
            ::cfsetospeed(&settings, speed);
        }
        if (::tcsetattr(fd_, TCSANOW, &settings) != 0) {
            const std::string error = systemError("cannot configure " + path_);
            closeFd();
            return error;
        }
        return {};
    }

private:
    std::string path_;
    int baud_;
};

// Why libserialport found no port at `path`, in words that say what to do: the device may be
// unplugged (nothing there), or the path is something else (a capture file, /dev/null).
std::string whyNoSerialPort(const std::string& path) {
    struct stat info {};
    if (::stat(path.c_str(), &info) != 0)
        return "no serial port " + path + " (is the device plugged in? `magheadd --list-ports` lists them)";
    if (S_ISREG(info.st_mode))
        return path + " is a regular file, not a serial port (a capture is read with --device file:" + path +
               ")";
    if (S_ISDIR(info.st_mode)) return path + " is a directory, not a serial port";
    return path +
           " is no serial port that libserialport knows (`magheadd --list-ports` lists them; any tty "
           "is read with --device tty:" +
           path + ")";
}

// A real serial port through libserialport; reads and writes go through its file descriptor.
class SerialPortSource final : public FdSource {
public:
    SerialPortSource(std::string path, int baud) : path_(std::move(path)), baud_(baud) {}
    ~SerialPortSource() override { release(); }
    void close() override { release(); }

    std::string open() override {
        release();
        if (sp_get_port_by_name(path_.c_str(), &port_) != SP_OK) {
            port_ = nullptr;
            return whyNoSerialPort(path_);
        }
        if (sp_open(port_, SP_MODE_READ_WRITE) != SP_OK) {
            std::string error = "cannot open " + path_ + ": " + lastPortError();
            release();
            return error;
        }
        const bool configured = sp_set_baudrate(port_, baud_) == SP_OK && sp_set_bits(port_, 8) == SP_OK &&
                                sp_set_parity(port_, SP_PARITY_NONE) == SP_OK &&
                                sp_set_stopbits(port_, 1) == SP_OK &&
                                sp_set_flowcontrol(port_, SP_FLOWCONTROL_NONE) == SP_OK;
        if (!configured) {
            std::string error =
                "cannot set " + path_ + " to " + std::to_string(baud_) + " 8N1: " + lastPortError();
            release();
            return error;
        }
        if (sp_get_port_handle(port_, &fd_) != SP_OK) {
            std::string error = "no file descriptor for " + path_;
            release();
            return error;
        }
        return {};
    }

private:
    static std::string lastPortError() {
        char* message = sp_last_error_message();
        std::string text = message ? message : "unknown error";
        sp_free_error_message(message);
        return text;
    }
    void release() {
        fd_ = -1;  // owned by the port
        if (port_) {
            sp_close(port_);
            sp_free_port(port_);
            port_ = nullptr;
        }
    }
    std::string path_;
    int baud_;
    sp_port* port_ = nullptr;
};

// A connect that gives up after kConnectTimeoutMs, so that a bridge that never answers cannot hold
// the I/O thread (and SIGTERM) longer than that. An error, empty once connected.
constexpr int kConnectTimeoutMs = 1000;
std::string connectWithin(int fd, const sockaddr* address, socklen_t length) {
    if (::connect(fd, address, length) == 0) return {};
    if (errno != EINPROGRESS) return std::strerror(errno);
    pollfd writable{fd, POLLOUT, 0};
    const int ready = ::poll(&writable, 1, kConnectTimeoutMs);
    if (ready == 0) return "no answer within " + std::to_string(kConnectTimeoutMs) + " ms";
    if (ready < 0) return std::strerror(errno);
    int status = 0;
    socklen_t size = sizeof status;
    if (::getsockopt(fd, SOL_SOCKET, SO_ERROR, &status, &size) != 0) return std::strerror(errno);
    return status == 0 ? std::string() : std::string(std::strerror(status));
}

class TcpSource final : public FdSource {
public:
    TcpSource(std::string host, int port) : host_(std::move(host)), port_(port) {}
    std::string open() override {
        closeFd();
        addrinfo hints{};
        hints.ai_family = AF_UNSPEC;
        hints.ai_socktype = SOCK_STREAM;
        addrinfo* addresses = nullptr;
        const std::string service = std::to_string(port_);
        if (const int status = ::getaddrinfo(host_.c_str(), service.c_str(), &hints, &addresses); status != 0)
            return "cannot resolve " + host_ + ": " + ::gai_strerror(status);
        std::string error = "cannot connect to " + host_ + ":" + service;
        for (addrinfo* address = addresses; address; address = address->ai_next) {
            fd_ = ::socket(address->ai_family, address->ai_socktype | SOCK_CLOEXEC | SOCK_NONBLOCK,
                           address->ai_protocol);
            if (fd_ < 0) continue;
            if (const std::string failed = connectWithin(fd_, address->ai_addr, address->ai_addrlen);
                failed.empty()) {
                const int on = 1;
                ::setsockopt(fd_, IPPROTO_TCP, TCP_NODELAY, &on, sizeof on);
                ::freeaddrinfo(addresses);
                return {};
            } else {
                error = "cannot connect to " + host_ + ":" + service + ": " + failed;
            }
            closeFd();
        }
        ::freeaddrinfo(addresses);
        return error;
    }

private:
    std::string host_;
    int port_;
};

// A raw capture; the end of the file is the end of the work.
class FileSource final : public FdSource {
public:
    explicit FileSource(std::string path) : path_(std::move(path)) {}
    std::string open() override {
        closeFd();
        if (const std::string problem = settings::checkUserFile(path_); !problem.empty())
            return "cannot open the capture " + problem;
        fd_ = ::open(path_.c_str(), O_RDONLY | O_CLOEXEC);
        if (fd_ < 0) return systemError("cannot open capture " + path_);
        return {};
    }

protected:
    ReadOutcome::Kind endOfStreamKind() const override { return ReadOutcome::Kind::end; }

private:
    std::string path_;
};

bool resolvesIntoPts(const std::string& path) {
    std::error_code error;
    const auto real = std::filesystem::canonical(path, error);
    return !error && real.string().rfind("/dev/pts/", 0) == 0;
}

}  // namespace

std::string parseDeviceSpec(const std::string& device, DeviceSpec& spec) {
    auto startsWith = [&](const char* prefix) { return device.rfind(prefix, 0) == 0; };
    if (device.empty()) return "empty device string";
    if (startsWith("tcp://")) {
        const std::string rest = device.substr(6);
        const auto colon = rest.rfind(':');
        if (colon == std::string::npos || colon == 0) return "expected tcp://HOST:PORT, got '" + device + "'";
        spec.kind = DeviceSpec::Kind::tcp;
        spec.path = rest.substr(0, colon);
        if (spec.path.size() > 2 && spec.path.front() == '[' && spec.path.back() == ']')
            spec.path = spec.path.substr(1, spec.path.size() - 2);
        char* end = nullptr;
        const long port = std::strtol(rest.c_str() + colon + 1, &end, 10);
        if (*end != '\0' || port < 1 || port > 65535) return "bad TCP port in '" + device + "'";
        spec.port = static_cast<int>(port);
        return {};
    }
    auto takeRest = [&](std::size_t prefix_length, DeviceSpec::Kind kind, const char* what) -> std::string {
        spec.kind = kind;
        spec.path = device.substr(prefix_length);
        return spec.path.empty() ? std::string("missing ") + what + " after '" + device + "'" : std::string();
    };
    if (startsWith("file:")) return takeRest(5, DeviceSpec::Kind::file, "a capture path");
    if (startsWith("lcm:")) return takeRest(4, DeviceSpec::Kind::lcm, "an LCM channel");
    if (startsWith("tty:")) return takeRest(4, DeviceSpec::Kind::tty, "a tty path");
    if (device.find("://") != std::string::npos) return "unknown transport in '" + device + "'";
    spec.kind = resolvesIntoPts(device) ? DeviceSpec::Kind::tty : DeviceSpec::Kind::serial;
    spec.path = device;
    return {};
}

std::unique_ptr<ByteSource> makeByteSource(const DeviceSpec& spec, int baud) {
    switch (spec.kind) {
        case DeviceSpec::Kind::serial:
            return std::make_unique<SerialPortSource>(spec.path, baud);
        case DeviceSpec::Kind::tty:
            return std::make_unique<TtySource>(spec.path, baud);
        case DeviceSpec::Kind::tcp:
            return std::make_unique<TcpSource>(spec.path, spec.port);
        case DeviceSpec::Kind::file:
            return std::make_unique<FileSource>(spec.path);
        case DeviceSpec::Kind::lcm:
            return nullptr;
    }
    return nullptr;
}

std::vector<std::string> listSerialPorts() {
    std::vector<std::string> lines;
    sp_port** ports = nullptr;
    if (sp_list_ports(&ports) != SP_OK) return lines;
    for (sp_port** port = ports; *port; ++port) {
        std::string line = sp_get_port_name(*port);
        if (const char* description = sp_get_port_description(*port)) line += "  " + std::string(description);
        int vendor = 0, product = 0;
        if (sp_get_port_transport(*port) == SP_TRANSPORT_USB &&
            sp_get_port_usb_vid_pid(*port, &vendor, &product) == SP_OK) {
            char ids[16];
            std::snprintf(ids, sizeof ids, "  %04x:%04x", vendor, product);
            line += ids;
            if (vendor == 0x2639) line += "  (Xsens)";
        }
        lines.push_back(line);
    }
    sp_free_port_list(ports);
    return lines;
}

}  // namespace maghead::daemon
