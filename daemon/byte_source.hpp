#pragma once

// Where the Xbus bytes come from. The device string picks the transport:
//   /dev/ttyUSB0, /dev/ttyS0, ...  a serial port, through libserialport (enumeration, USB info)
//   tty:PATH, or a PATH that resolves into /dev/pts/   any tty through plain termios: ptys (the
//                                  simulator, socat) which libserialport refuses
//   tcp://HOST:PORT                a serial-to-Ethernet bridge
//   file:CAPTURE                   a raw capture, replayed (paced by the device clock unless --fast)
//   lcm:CHANNEL                    not bytes: imu_sample_t messages (see lcm_source.hpp)

#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

namespace maghead::daemon {

struct DeviceSpec {
    enum class Kind { serial, tty, tcp, file, lcm };
    Kind kind = Kind::serial;
    std::string path;  ///< serial/tty/file path, LCM channel, or TCP host
    int port = 0;      ///< TCP port
};

/// Parses a device string; returns an error message, empty on success.
std::string parseDeviceSpec(const std::string& device, DeviceSpec& spec);

struct ReadOutcome {
    enum class Kind {
        data,     ///< `bytes` bytes were read
        timeout,  ///< nothing within the timeout (the device may just be quiet)
        gone,     ///< the device went away (unplugged, connection closed): close and reopen
        end,      ///< end of a replayed file: nothing more will come
    };
    Kind kind = Kind::timeout;
    std::size_t bytes = 0;
};

class ByteSource {
public:
    virtual ~ByteSource() = default;
    /// Opens the device; returns an error a person can act on, empty on success.
    virtual std::string open() = 0;
    virtual void close() = 0;
    /// Waits at most timeout_ms for bytes.
    virtual ReadOutcome read(std::span<std::uint8_t> buffer, int timeout_ms) = 0;
    /// Writes all bytes (commands to the device); false if the device is gone.
    virtual bool write(std::span<const std::uint8_t> bytes) = 0;
    /// The reason for the last `gone` or failed write.
    const std::string& lastError() const { return last_error_; }

protected:
    std::string last_error_;
};

/// A byte source for a spec of kind serial, tty, tcp or file.
std::unique_ptr<ByteSource> makeByteSource(const DeviceSpec& spec, int baud);

/// Serial ports libserialport finds on this machine, one line each ("/dev/ttyUSB0  FTDI ...  2639:0017").
std::vector<std::string> listSerialPorts();

}  // namespace maghead::daemon
