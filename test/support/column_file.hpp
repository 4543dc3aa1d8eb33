#pragma once
// The project's column files (`.cols.xz`, data/broad/): the C++ reader. The format is defined,
// and the files are made, by tools/data/colfile.py; both readers decode the same bytes.

#include <cstdint>
#include <string>
#include <vector>

namespace maghead::test {

struct ColumnFile {
    std::vector<std::string> names;
    std::vector<char> types;                   ///< 'f' float32 or 'd' float64, per column
    std::vector<std::vector<double>> columns;  ///< the values (float32 widened exactly)
    double sample_rate_hz = 0.0;               ///< 0 when the file does not say
    std::string comment;                       ///< the CSV's comment lines, without "# ", joined by '\n'

    std::size_t rows() const { return columns.empty() ? 0 : columns.front().size(); }
    /// The column of that name; throws std::runtime_error if there is none.
    const std::vector<double>& column(const std::string& name) const;
};

/// Reads and decodes a .cols.xz file; throws std::runtime_error naming the file and the problem.
ColumnFile readColumnFile(const std::string& path);
/// Decodes the decompressed bytes (header and columns).
ColumnFile decodeColumnFile(const std::vector<std::uint8_t>& body, const std::string& source);

/// colfile.py's digest: CRC-32 (zlib's) over every value, column by column, as its type's
/// little-endian bytes, NaN as the quiet NaN.
std::uint32_t columnDigest(const ColumnFile& file);

/// Writes the CSV interchange format (comment lines, header, one row per sample; float32 values
/// in the shortest form that reads back to the same float32, float64 in the shortest that reads
/// back to the same double, NaN as "nan"): what maghead-offline and a user's tools read.
void writeCsv(const ColumnFile& file, const std::string& path);

}  // namespace maghead::test
