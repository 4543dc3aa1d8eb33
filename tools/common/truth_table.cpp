#include "truth_table.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "common/angles.hpp"
#include "csv.hpp"

namespace maghead::tools {

TruthLoadResult loadTruthCsv(const std::string& path, std::string_view time_column,
                             std::string_view heading_column, double time_scale) {
    TruthLoadResult result;
    TruthTable table;
    std::size_t time_index = 0, heading_index = 0;
    const auto header = [&](const CsvFields& fields) -> std::string {
        const auto time_at = std::find(fields.begin(), fields.end(), time_column);
        const auto heading_at = std::find(fields.begin(), fields.end(), heading_column);
        if (time_at == fields.end() || heading_at == fields.end()) {
            std::string names;
            for (std::size_t i = 0; i < fields.size(); ++i) names += (i ? ", " : "") + std::string(fields[i]);
            return "the header needs columns '" + std::string(time_column) + "' and '" +
                   std::string(heading_column) + "'; it has: " + names;
        }
        time_index = static_cast<std::size_t>(time_at - fields.begin());
        heading_index = static_cast<std::size_t>(heading_at - fields.begin());
        return {};
    };
    const auto row = [&](const CsvFields& fields) -> std::string {
        auto t = parseNumber(fields[time_index]);
        if (t) *t *= time_scale;
        const auto heading = parseNumber(fields[heading_index]);
        if (!t)
            return "'" + std::string(time_column) + "' is not a finite number: '" +
                   std::string(fields[time_index]) + "'";
        if (!heading)
            return "'" + std::string(heading_column) + "' is not a finite number: '" +
                   std::string(fields[heading_index]) + "'";
        if (!table.t_s.empty() && *t <= table.t_s.back())
            return "time " + std::string(fields[time_index]) + " does not increase";
        table.t_s.push_back(*t);
        table.heading_deg.push_back(*heading);
        return {};
    };
    const auto finish = [&]() -> std::string {
        return table.t_s.size() < 2 ? "fewer than two data lines" : "";
    };
    result.error = readCsvLines(path, "truth file", header, row, finish);
    if (result.error.empty()) result.table = std::move(table);
    return result;
}

std::optional<double> TruthInterpolator::headingAt(double t_s) {
    const std::vector<double>& times = table_.t_s;
    if (!(t_s >= times.front() && t_s <= times.back())) return std::nullopt;
    // Increasing queries stay in this segment or move to the next; anything else searches.
    if (segment_ + 2 < times.size() && t_s > times[segment_ + 1] && t_s <= times[segment_ + 2]) {
        ++segment_;
    } else if (t_s < times[segment_] || t_s > times[segment_ + 1]) {
        const auto after = std::upper_bound(times.begin(), times.end(), t_s);
        segment_ = std::min(static_cast<std::size_t>(after - times.begin()), times.size() - 1) - 1;
    }
    const double t0 = times[segment_], t1 = times[segment_ + 1];
    const double h0 = table_.heading_deg[segment_], h1 = table_.heading_deg[segment_ + 1];
    const double fraction = (t_s - t0) / (t1 - t0);
    return wrapDeg360(h0 + fraction * wrapDeg180(h1 - h0));
}

CsvColumnsResult loadCsvColumns(const std::string& path, const std::vector<std::string>& numeric_columns,
                                const std::vector<std::string>& word_columns) {
    CsvColumnsResult result;
    CsvColumns table;
    std::vector<std::size_t> numeric_index, word_index;  // field positions of the columns found
    const auto header = [&](const CsvFields& fields) -> std::string {
        auto find = [&](const std::vector<std::string>& wanted, std::vector<std::string>& names,
                        std::vector<std::size_t>& index) {
            for (const std::string& name : wanted) {
                const auto at = std::find(fields.begin(), fields.end(), name);
                if (at == fields.end()) continue;
                names.push_back(name);
                index.push_back(static_cast<std::size_t>(at - fields.begin()));
            }
        };
        find(numeric_columns, table.numeric_names, numeric_index);
        find(word_columns, table.word_names, word_index);
        table.numbers.resize(numeric_index.size());
        table.words.resize(word_index.size());
        return {};
    };
    const auto row = [&](const CsvFields& fields) -> std::string {
        for (std::size_t k = 0; k < numeric_index.size(); ++k) {
            const std::string_view field = fields[numeric_index[k]];
            const std::optional<double> value = parseNumberOrNan(field);
            if (!value)
                return "'" + table.numeric_names[k] + "' is not a number: '" + std::string(field) + "'";
            table.numbers[k].push_back(*value);
        }
        for (std::size_t k = 0; k < word_index.size(); ++k)
            table.words[k].emplace_back(fields[word_index[k]]);
        ++table.rows;
        return {};
    };
    result.error = readCsvLines(path, "CSV file", header, row, [] { return std::string(); });
    if (result.error.empty()) result.table = std::move(table);
    return result;
}

const std::vector<double>* CsvColumns::number(std::string_view name) const {
    for (std::size_t k = 0; k < numeric_names.size(); ++k)
        if (numeric_names[k] == name) return &numbers[k];
    return nullptr;
}

const std::vector<std::string>* CsvColumns::word(std::string_view name) const {
    for (std::size_t k = 0; k < word_names.size(); ++k)
        if (word_names[k] == name) return &words[k];
    return nullptr;
}

double ErrorStats::mean() const {
    if (count == 0) return std::numeric_limits<double>::quiet_NaN();
    return sum / static_cast<double>(count);
}

double ErrorStats::rmse() const {
    if (count == 0) return std::numeric_limits<double>::quiet_NaN();
    return std::sqrt(sum_squares / static_cast<double>(count));
}

}  // namespace maghead::tools
