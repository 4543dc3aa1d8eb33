#include "column_file.hpp"

#include <lzma.h>

#include <bit>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <iterator>
#include <limits>
#include <stdexcept>

namespace maghead::test {

namespace {

static_assert(std::endian::native == std::endian::little,
              "the column file reader assumes a little-endian host");

constexpr char kMagic[8] = {'M', 'A', 'G', 'H', 'C', 'O', 'L', 'S'};
constexpr std::uint32_t kVersion = 1;

class Reader {
public:
    Reader(const std::vector<std::uint8_t>& bytes, const std::string& source)
        : bytes_(bytes), source_(source) {}

    template <typename T>
    T get() {
        T value;
        std::memcpy(&value, take(sizeof(T)), sizeof(T));
        return value;
    }
    std::string text(std::size_t length) {
        const auto* start = take(length);
        return std::string(reinterpret_cast<const char*>(start), length);
    }
    const std::uint8_t* take(std::size_t length) {
        if (length > bytes_.size() - offset_)
            throw std::runtime_error(source_ + ": truncated (" + std::to_string(bytes_.size()) + " bytes)");
        const std::uint8_t* start = bytes_.data() + offset_;
        offset_ += length;
        return start;
    }
    std::size_t left() const { return bytes_.size() - offset_; }

private:
    const std::vector<std::uint8_t>& bytes_;
    const std::string& source_;
    std::size_t offset_ = 0;
};

std::vector<std::uint8_t> decompress(const std::vector<std::uint8_t>& input, const std::string& source) {
    lzma_stream stream = LZMA_STREAM_INIT;
    if (lzma_stream_decoder(&stream, UINT64_MAX, 0) != LZMA_OK)
        throw std::runtime_error(source + ": cannot start the xz decoder");
    std::vector<std::uint8_t> output(std::max<std::size_t>(input.size() * 4, 4096));
    stream.next_in = input.data();
    stream.avail_in = input.size();
    stream.next_out = output.data();
    stream.avail_out = output.size();
    lzma_ret result = LZMA_OK;
    while (result == LZMA_OK) {
        if (stream.avail_out == 0) {
            const std::size_t used = output.size();
            output.resize(used * 2);
            stream.next_out = output.data() + used;
            stream.avail_out = output.size() - used;
        }
        result = lzma_code(&stream, LZMA_FINISH);
    }
    const std::size_t produced = output.size() - stream.avail_out;
    lzma_end(&stream);
    if (result != LZMA_STREAM_END)
        throw std::runtime_error(source + ": not a valid xz stream (liblzma error " +
                                 std::to_string(static_cast<int>(result)) + ")");
    output.resize(produced);
    return output;
}

std::size_t typeSize(char type) {
    return type == 'f' ? 4 : 8;
}

}  // namespace

const std::vector<double>& ColumnFile::column(const std::string& name) const {
    for (std::size_t i = 0; i < names.size(); ++i)
        if (names[i] == name) return columns[i];
    throw std::runtime_error("column file: no column " + name);
}

ColumnFile decodeColumnFile(const std::vector<std::uint8_t>& body, const std::string& source) {
    Reader in(body, source);
    if (body.size() < sizeof kMagic || std::memcmp(in.take(sizeof kMagic), kMagic, sizeof kMagic) != 0)
        throw std::runtime_error(source + ": not a column file (no MAGHCOLS magic)");
    const auto version = in.get<std::uint32_t>();
    if (version != kVersion)
        throw std::runtime_error(source + ": version " + std::to_string(version) + ", this reader knows " +
                                 std::to_string(kVersion));
    const auto count = in.get<std::uint32_t>();
    const auto rows = in.get<std::uint64_t>();
    ColumnFile file;
    file.sample_rate_hz = in.get<double>();
    file.comment = in.text(in.get<std::uint32_t>());
    for (std::uint32_t c = 0; c < count; ++c) {
        const char type = in.get<char>();
        if (type != 'f' && type != 'd')
            throw std::runtime_error(source + ": unknown column type '" + std::string(1, type) + "'");
        file.types.push_back(type);
        file.names.push_back(in.text(in.get<std::uint8_t>()));
    }
    std::uint64_t expected = 0;
    for (const char type : file.types) expected += rows * typeSize(type);
    if (rows > body.size() || expected != in.left())
        throw std::runtime_error(source + ": " + std::to_string(in.left()) + " bytes of data where " +
                                 std::to_string(count) + " columns of " + std::to_string(rows) +
                                 " rows take " + std::to_string(expected));
    for (const char type : file.types) {
        std::vector<double> values(rows);
        for (auto& value : values)
            value = type == 'f' ? static_cast<double>(in.get<float>()) : in.get<double>();
        file.columns.push_back(std::move(values));
    }
    return file;
}

ColumnFile readColumnFile(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw std::runtime_error(path + ": cannot open");
    const std::vector<std::uint8_t> compressed((std::istreambuf_iterator<char>(in)),
                                               std::istreambuf_iterator<char>());
    return decodeColumnFile(decompress(compressed, path), path);
}

std::uint32_t columnDigest(const ColumnFile& file) {
    std::uint32_t crc = 0;
    for (std::size_t c = 0; c < file.columns.size(); ++c) {
        std::vector<std::uint8_t> bytes;
        bytes.reserve(file.columns[c].size() * 8);
        for (const double value : file.columns[c]) {
            std::uint8_t raw[8];
            if (file.types[c] == 'f') {
                const float f =
                    std::isnan(value) ? std::numeric_limits<float>::quiet_NaN() : static_cast<float>(value);
                std::memcpy(raw, &f, 4);
                bytes.insert(bytes.end(), raw, raw + 4);
            } else {
                const double d = std::isnan(value) ? std::numeric_limits<double>::quiet_NaN() : value;
                std::memcpy(raw, &d, 8);
                bytes.insert(bytes.end(), raw, raw + 8);
            }
        }
        crc = lzma_crc32(bytes.data(), bytes.size(), crc);
    }
    return crc;
}

void writeCsv(const ColumnFile& file, const std::string& path) {
    std::ofstream out(path);
    if (!out) throw std::runtime_error(path + ": cannot write");
    std::size_t start = 0;
    while (!file.comment.empty() && start <= file.comment.size()) {
        const std::size_t end = std::min(file.comment.find('\n', start), file.comment.size());
        out << "# " << file.comment.substr(start, end - start) << '\n';
        start = end + 1;
    }
    for (std::size_t c = 0; c < file.names.size(); ++c) out << (c ? "," : "") << file.names[c];
    out << '\n';
    std::string line;
    char cell[40];
    for (std::size_t r = 0; r < file.rows(); ++r) {
        line.clear();
        for (std::size_t c = 0; c < file.columns.size(); ++c) {
            if (c) line += ',';
            const double value = file.columns[c][r];
            if (std::isnan(value)) {
                line += "nan";
                continue;
            }
            const auto written = file.types[c] == 'f'
                                     ? std::to_chars(cell, cell + sizeof cell, static_cast<float>(value))
                                     : std::to_chars(cell, cell + sizeof cell, value);
            line.append(cell, written.ptr);
        }
        line += '\n';
        out << line;
    }
    if (!out) throw std::runtime_error(path + ": write failed");
}

}  // namespace maghead::test
