#pragma once

#include <cstddef>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace maghead::tools {

/// Heading truth over time, as the simulator writes it (`maghead-sim --truth FILE`): a CSV file with
/// a header line naming the columns; only the time and heading columns are read.
struct TruthTable {
    std::vector<double> t_s;          ///< strictly increasing, s (whatever the column's unit)
    std::vector<double> heading_deg;  ///< deg, any range (wrapped when used)
};

struct [[nodiscard]] TruthLoadResult {
    std::optional<TruthTable> table;
    std::string error;  ///< "FILE:LINE: what is wrong" when table is empty
};

/// Reads a truth CSV. Lines that are empty or start with '#' are skipped; the first other line is
/// the header. Every data line must have as many fields as the header, finite numbers in the two
/// columns, and a time greater than the line before. At least two data lines.
/// time_scale turns the time column into seconds (1e-6 for the simulator's device_time_us).
TruthLoadResult loadTruthCsv(const std::string& path, std::string_view time_column = "t_s",
                             std::string_view heading_column = "heading_deg", double time_scale = 1.0);

/// Linear interpolation of the truth heading, along the shorter arc between two rows. Queries in
/// increasing time (the usual case) cost O(1): a cursor remembers the last segment.
class TruthInterpolator {
public:
    explicit TruthInterpolator(const TruthTable& table) : table_(table) {}

    /// The heading at t_s in [0, 360), or nothing outside the table's time span.
    std::optional<double> headingAt(double t_s);

    double firstTime() const { return table_.t_s.front(); }
    double lastTime() const { return table_.t_s.back(); }

private:
    const TruthTable& table_;
    std::size_t segment_ = 0;  ///< index i of the segment [t_i, t_i+1] used last
};

/// Named columns of a CSV file in the same layout (lines that are empty or start with '#'
/// skipped, then a header line naming the columns): the simulator's truth, the interchange format,
/// maghead-offline's output. Numeric columns take numbers or "nan"; word columns any text.
struct CsvColumns {
    std::vector<std::string> numeric_names, word_names;  ///< the columns found, as asked for
    std::vector<std::vector<double>> numbers;            ///< per numeric column found
    std::vector<std::vector<std::string>> words;         ///< per word column found
    std::size_t rows = 0;

    /// The numeric column of that name, or nothing when the file has none.
    const std::vector<double>* number(std::string_view name) const;
    const std::vector<std::string>* word(std::string_view name) const;
};

struct [[nodiscard]] CsvColumnsResult {
    std::optional<CsvColumns> table;
    std::string error;  ///< "FILE:LINE: what is wrong" when table is empty
};

/// Reads the asked-for columns that the header has; the others are left out, not an error.
CsvColumnsResult loadCsvColumns(const std::string& path, const std::vector<std::string>& numeric_columns,
                                const std::vector<std::string>& word_columns = {});

/// Running heading-error figures without storing the errors.
struct ErrorStats {
    std::size_t count = 0;
    double sum = 0.0;
    double sum_squares = 0.0;
    double max_abs = 0.0;

    void add(double error_deg) {
        ++count;
        sum += error_deg;
        sum_squares += error_deg * error_deg;
        const double magnitude = error_deg < 0.0 ? -error_deg : error_deg;
        if (magnitude > max_abs) max_abs = magnitude;
    }
    /// Root mean square, NaN without samples.
    double rmse() const;
    /// The mean (the bias), NaN without samples.
    double mean() const;
};

}  // namespace maghead::tools
