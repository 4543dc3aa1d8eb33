#pragma once

// The one CSV reader of the tools and the tests: the layout of the interchange format, the
// simulator's truth and maghead-offline's output (data/README.md). Blank lines and lines starting
// with '#' are skipped, the first other line is the header, every later line has as many
// comma-separated fields as it; fields are trimmed of blanks.

#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace maghead::tools {

using CsvFields = std::vector<std::string_view>;
/// Looks at one line's fields; returns what is wrong with them, empty to go on.
using CsvFieldsCheck = std::function<std::string(const CsvFields&)>;

/// Reads `path` a line at a time: `header` sees the header, `row` every data line, `finish` runs
/// after the last line. Returns the first problem as "PATH:LINE: what" (a file that cannot be
/// opened or has no header is one), empty when all went well. `what` names the file in messages.
[[nodiscard]] std::string readCsvLines(const std::string& path, std::string_view what, const CsvFieldsCheck& header,
                         const CsvFieldsCheck& row, const std::function<std::string()>& finish);

/// A finite number taking the whole field, or nothing.
std::optional<double> parseNumber(std::string_view field);
/// As parseNumber, and "nan" (any case) for a value that is missing, as the interchange format has.
std::optional<double> parseNumberOrNan(std::string_view field);

/// The index of the field named `name` in a header, or nothing.
std::optional<std::size_t> columnIndex(const CsvFields& header, std::string_view name);

}  // namespace maghead::tools
