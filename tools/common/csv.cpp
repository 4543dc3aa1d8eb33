#include "csv.hpp"

#include <charconv>
#include <cmath>
#include <fstream>
#include <limits>

namespace maghead::tools {
namespace {

std::string_view trim(std::string_view text) {
    const auto first = text.find_first_not_of(" \t\r");
    if (first == std::string_view::npos) return {};
    const auto last = text.find_last_not_of(" \t\r");
    return text.substr(first, last - first + 1);
}

CsvFields splitFields(std::string_view line) {
    CsvFields fields;
    std::size_t start = 0;
    while (true) {
        const auto comma = line.find(',', start);
        fields.push_back(trim(line.substr(start, comma == std::string_view::npos ? comma : comma - start)));
        if (comma == std::string_view::npos) break;
        start = comma + 1;
    }
    return fields;
}

}  // namespace

std::optional<double> parseNumber(std::string_view field) {
    double value = 0.0;
    const char* end = field.data() + field.size();
    const auto [ptr, ec] = std::from_chars(field.data(), end, value);
    if (ec != std::errc() || ptr != end || !std::isfinite(value)) return std::nullopt;
    return value;
}

std::optional<double> parseNumberOrNan(std::string_view field) {
    if (field == "nan" || field == "NaN" || field == "NAN") return std::numeric_limits<double>::quiet_NaN();
    return parseNumber(field);
}

std::optional<std::size_t> columnIndex(const CsvFields& header, std::string_view name) {
    for (std::size_t i = 0; i < header.size(); ++i)
        if (header[i] == name) return i;
    return std::nullopt;
}

std::string readCsvLines(const std::string& path, std::string_view what, const CsvFieldsCheck& header,
                         const CsvFieldsCheck& row, const std::function<std::string()>& finish) {
    std::ifstream in(path);
    if (!in) return path + ": cannot open the " + std::string(what);
    std::size_t field_count = 0;
    std::string line;
    int line_number = 0;
    auto at = [&](const std::string& problem) {
        return path + ":" + std::to_string(line_number) + ": " + problem;
    };
    while (std::getline(in, line)) {
        ++line_number;
        const std::string_view text = trim(line);
        if (text.empty() || text.front() == '#') continue;
        const CsvFields fields = splitFields(text);
        std::string problem;
        if (field_count == 0) {
            field_count = fields.size();
            problem = header(fields);
        } else if (fields.size() != field_count) {
            problem = "expected " + std::to_string(field_count) + " fields as in the header, got " +
                      std::to_string(fields.size());
        } else {
            problem = row(fields);
        }
        if (!problem.empty()) return at(problem);
    }
    if (field_count == 0) return at("no header line");
    const std::string problem = finish();
    return problem.empty() ? std::string() : at(problem);
}

}  // namespace maghead::tools
