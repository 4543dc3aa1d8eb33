// maghead-dump FILE|-: decodes a raw Xbus byte stream (a capture of what an MTi sends) into one
// JSON object per line on stdout, and a summary on stderr. What a user attaches to a bug report.
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <string>
#include <string_view>
#include <vector>

#include "command_line.hpp"
#include "common/revision.hpp"
#include "json_lines.hpp"
#include "xbus/framer.hpp"
#include "xbus/mtdata2.hpp"

namespace {

constexpr const char* kUsage =
    "Usage: maghead-dump FILE|-\n"
    "  or:  maghead-dump --version\n"
    "Decodes a raw Xsens Xbus byte stream (FILE, or - for standard input) into one JSON object per\n"
    "line: each MTData2 message with the items it carries (device units, device order, no frame\n"
    "conversion), any other message as {\"mid\", \"message\"}. A summary goes to standard error.\n"
    "Capture a stream with, e.g.: stty -F /dev/ttyUSB0 115200 raw && cat /dev/ttyUSB0 > capture.bin\n";

}  // namespace

int main(int argc, char** argv) {
    bool version = false, help = false;
    std::vector<std::string> paths;
    maghead::settings::CommandLine options;
    options.versionAndHelp(&version, &help);
    options.positional(&paths, 1);
    if (!options.parse(argc, argv)) {
        std::fprintf(stderr, "maghead-dump: %s\n%s", options.error().c_str(), kUsage);
        return 2;
    }
    if (version) {
        std::puts(maghead::versionLine("maghead-dump").c_str());
        return 0;
    }
    if (help || paths.empty()) {
        std::fputs(kUsage, help ? stdout : stderr);
        return help ? 0 : 2;
    }
    const std::string& path = paths.front();
    FILE* input = path == "-" ? stdin : std::fopen(path.c_str(), "rb");
    if (!input) {
        std::fprintf(stderr, "maghead-dump: cannot open %s: %s\n", path.c_str(), std::strerror(errno));
        return 1;
    }

    maghead::xbus::Framer framer;
    maghead::xbus::MtData2 message;
    std::string line;
    std::uint64_t mtdata2_messages = 0;
    std::uint64_t other_messages = 0;
    std::uint64_t unknown_packets = 0;
    std::uint64_t malformed_packets = 0;
    auto on_frame = [&](const maghead::xbus::Frame& frame) {
        line.clear();
        if (frame.mid == maghead::xbus::mid::kMtData2) {
            maghead::xbus::decodeMtData2(frame.payload, message);
            ++mtdata2_messages;
            unknown_packets += message.unknown_packets;
            malformed_packets += message.malformed_packets + (message.truncated ? 1 : 0);
            maghead::dump::appendMtData2Json(line, message);
        } else {
            ++other_messages;
            maghead::dump::appendOtherJson(line, frame);
        }
        line += '\n';
        std::fwrite(line.data(), 1, line.size(), stdout);
    };

    std::vector<std::uint8_t> chunk(1 << 16);
    bool read_error = false;
    while (true) {
        const std::size_t n = std::fread(chunk.data(), 1, chunk.size(), input);
        if (n > 0) framer.feed(std::span<const std::uint8_t>(chunk.data(), n), on_frame);
        if (n < chunk.size()) {
            read_error = std::ferror(input) != 0;
            break;
        }
    }
    framer.finish(on_frame);
    if (input != stdin) std::fclose(input);
    std::fflush(stdout);

    const auto& s = framer.stats();
    std::fprintf(
        stderr,
        "maghead-dump: %llu bytes, %llu frames, %llu MTData2 messages, %llu other messages, "
        "%llu checksum errors, %llu oversize, %llu bytes discarded, %llu unknown packets, "
        "%llu malformed packets\n",
        static_cast<unsigned long long>(s.bytes), static_cast<unsigned long long>(s.frames),
        static_cast<unsigned long long>(mtdata2_messages), static_cast<unsigned long long>(other_messages),
        static_cast<unsigned long long>(s.checksum_errors), static_cast<unsigned long long>(s.oversize),
        static_cast<unsigned long long>(s.bytes_discarded), static_cast<unsigned long long>(unknown_packets),
        static_cast<unsigned long long>(malformed_packets));
    if (read_error) {
        std::fprintf(stderr, "maghead-dump: read error on %s: %s\n", path.c_str(), std::strerror(errno));
        return 1;
    }
    return 0;
}
