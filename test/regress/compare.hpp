#pragma once
// The regression suite's comparison: an expected file against what this build wrote, field by
// field, each field within its tolerance, and the differences as a unified-style diff.

#include <string>
#include <string_view>
#include <vector>

namespace maghead::regress {

/// How far a summary field may move; chosen by how the key ends (see kToleranceRules).
struct Tolerance {
    double absolute = 0.0;
    double relative = 0.0;  ///< of the expected value's magnitude
    bool exact() const { return absolute == 0.0 && relative == 0.0; }
};

Tolerance toleranceFor(std::string_view key);
/// The tolerance of JSON numbers in a dump (the decoded values: only a decoder change moves them).
inline constexpr double kJsonRelativeTolerance = 1e-9;

/// The rules as comment lines, for the header of every expected file and for --help.
std::string toleranceComment();

/// A field that differs beyond its tolerance, or is missing on one side.
struct Difference {
    std::string field;     ///< "error.scored.rmse_deg", "line 12 .acceleration[1]"
    std::string expected;  ///< the expected value, "(none)" when only got has it
    std::string got;       ///< this build's value, "(none)" when missing
    std::string note;      ///< "off by 0.031, tolerance 0.02"
};

/// `key: value` lines; '#' lines and blank lines are not compared.
std::vector<Difference> compareSummaries(const std::string& expected, const std::string& got);
/// JSON objects, one per line, compared value by value; '#' lines are not compared.
std::vector<Difference> compareJsonLines(const std::string& expected, const std::string& got);

/// "--- expected PATH / +++ got PATH / @@ case: N fields differ" and a -/+ pair per field
/// (at most `limit`, then how many more).
std::string formatDiff(const std::string& case_name, const std::string& expected_path,
                       const std::string& got_path, const std::vector<Difference>& differences,
                       std::size_t limit = 40);

}  // namespace maghead::regress
