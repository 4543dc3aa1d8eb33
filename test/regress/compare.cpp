#include "compare.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <optional>
#include <sstream>
#include <stdexcept>

#include "mini_json.hpp"

namespace maghead::regress {
namespace {

struct ToleranceRule {
    const char* suffix;
    Tolerance tolerance;
    const char* says;
};

// Wide enough for the last digits of a different compiler or library, narrow enough that any
// change to the estimator's behaviour a maintainer would care about shows (BROAD's heading
// RMSEs are about 1.6 deg).
constexpr ToleranceRule kToleranceRules[] = {
    {"_deg", {0.02, 0.0}, "*_deg (angles) within 0.02 deg"},
    {"_s", {0.01, 0.0}, "*_s (times) within 0.01 s"},
    {"_units", {0.0, 1e-3}, "*_units (magnetometer values) within 0.1 % of the expected value"},
};

std::string_view trim(std::string_view text) {
    const auto first = text.find_first_not_of(" \t\r");
    if (first == std::string_view::npos) return {};
    return text.substr(first, text.find_last_not_of(" \t\r") - first + 1);
}

std::optional<double> wholeNumber(const std::string& text) {
    if (text.empty()) return std::nullopt;
    char* end = nullptr;
    const double value = std::strtod(text.c_str(), &end);
    if (end != text.c_str() + text.size()) return std::nullopt;
    return value;
}

bool withinTolerance(double expected, double got, const Tolerance& tolerance) {
    if (std::isnan(expected) || std::isnan(got)) return std::isnan(expected) && std::isnan(got);
    return std::abs(got - expected) <= tolerance.absolute + tolerance.relative * std::abs(expected);
}

std::string shortNumber(double value) {
    char text[32];
    std::snprintf(text, sizeof text, "%.6g", value);
    return text;
}

std::string describe(const Tolerance& tolerance) {
    if (tolerance.relative > 0.0) return shortNumber(tolerance.relative * 100.0) + " %";
    return shortNumber(tolerance.absolute);
}

struct Line {
    int number = 0;  ///< in its file, from 1
    std::string text;
};

/// The lines that are compared: not blank, not '#' comments.
std::vector<Line> dataLines(const std::string& text) {
    std::vector<Line> lines;
    std::istringstream in(text);
    std::string line;
    for (int number = 1; std::getline(in, line); ++number) {
        const std::string_view content = trim(line);
        if (content.empty() || content.front() == '#') continue;
        lines.push_back({number, std::string(content)});
    }
    return lines;
}

struct SummaryField {
    std::string key, value;
};

std::vector<SummaryField> parseSummary(const std::string& text) {
    std::vector<SummaryField> fields;
    for (const Line& line : dataLines(text)) {
        const auto colon = line.text.find(':');
        if (colon == std::string::npos)
            fields.push_back({"line " + std::to_string(line.number), line.text});
        else
            fields.push_back({std::string(trim(std::string_view(line.text).substr(0, colon))),
                              std::string(trim(std::string_view(line.text).substr(colon + 1)))});
    }
    return fields;
}

std::optional<std::string> fieldDifference(const std::string& key, const std::string& expected,
                                           const std::string& got) {
    if (expected == got) return std::nullopt;
    const Tolerance tolerance = toleranceFor(key);
    const auto e = wholeNumber(expected), g = wholeNumber(got);
    if (tolerance.exact()) return "compared exactly";
    if (!e || !g) return "not a number";
    if (withinTolerance(*e, *g, tolerance)) return std::nullopt;
    return "off by " + shortNumber(*g - *e) + ", tolerance " + describe(tolerance);
}

const char* kindName(test::JsonValue::Kind kind) {
    switch (kind) {
        case test::JsonValue::Kind::Null:
            return "null";
        case test::JsonValue::Kind::Bool:
            return "a boolean";
        case test::JsonValue::Kind::Number:
            return "a number";
        case test::JsonValue::Kind::String:
            return "a string";
        case test::JsonValue::Kind::Array:
            return "an array";
        case test::JsonValue::Kind::Object:
            return "an object";
    }
    return "?";
}

std::string jsonText(const test::JsonValue& value) {
    switch (value.kind) {
        case test::JsonValue::Kind::Null:
            return "null";
        case test::JsonValue::Kind::Bool:
            return value.boolean ? "true" : "false";
        case test::JsonValue::Kind::Number:
            return value.text;
        case test::JsonValue::Kind::String:
            return '"' + value.text + '"';
        default:
            return kindName(value.kind);
    }
}

bool isInteger(const std::string& number_text) {
    return number_text.find_first_of(".eE") == std::string::npos;
}

void compareJson(const test::JsonValue& expected, const test::JsonValue& got, const std::string& path,
                 std::vector<Difference>& out) {
    using Kind = test::JsonValue::Kind;
    if (expected.kind != got.kind) {
        out.push_back({path, jsonText(expected), jsonText(got), "not the same kind of value"});
        return;
    }
    switch (expected.kind) {
        case Kind::Null:
            return;
        case Kind::Bool:
        case Kind::String:
            if (expected.boolean != got.boolean || expected.text != got.text)
                out.push_back({path, jsonText(expected), jsonText(got), ""});
            return;
        case Kind::Number: {
            if (expected.text == got.text) return;
            const double e = expected.number(), g = got.number();
            if (isInteger(expected.text) && isInteger(got.text)) {
                out.push_back({path, expected.text, got.text, "integers are compared exactly"});
            } else if (!withinTolerance(e, g, {0.0, kJsonRelativeTolerance})) {
                out.push_back({path, expected.text, got.text,
                               "off by " + shortNumber(g - e) + ", tolerance " +
                                   shortNumber(kJsonRelativeTolerance * 100.0) + " %"});
            }
            return;
        }
        case Kind::Array:
            for (std::size_t i = 0; i < std::max(expected.array.size(), got.array.size()); ++i) {
                const std::string element = path + "[" + std::to_string(i) + "]";
                if (i >= got.array.size())
                    out.push_back({element, jsonText(expected.array[i]), "(none)", ""});
                else if (i >= expected.array.size())
                    out.push_back({element, "(none)", jsonText(got.array[i]), ""});
                else
                    compareJson(expected.array[i], got.array[i], element, out);
            }
            return;
        case Kind::Object:
            for (const auto& [key, value] : expected.object) {
                if (const test::JsonValue* other = got.find(key))
                    compareJson(value, *other, path + "." + key, out);
                else
                    out.push_back({path + "." + key, jsonText(value), "(none)", ""});
            }
            for (const auto& [key, value] : got.object)
                if (!expected.find(key)) out.push_back({path + "." + key, "(none)", jsonText(value), ""});
            return;
    }
}

}  // namespace

Tolerance toleranceFor(std::string_view key) {
    for (const ToleranceRule& rule : kToleranceRules) {
        const std::string_view suffix = rule.suffix;
        if (key.size() >= suffix.size() && key.substr(key.size() - suffix.size()) == suffix)
            return rule.tolerance;
    }
    return {};
}

std::string toleranceComment() {
    std::string text = "# Compared field by field:";
    for (const ToleranceRule& rule : kToleranceRules) text += std::string(" ") + rule.says + ";";
    text += " every other field exactly.\n";
    return text;
}

std::vector<Difference> compareSummaries(const std::string& expected, const std::string& got) {
    const std::vector<SummaryField> want = parseSummary(expected), have = parseSummary(got);
    std::map<std::string, const SummaryField*> have_by_key, want_by_key;
    for (const SummaryField& field : have) have_by_key.emplace(field.key, &field);
    for (const SummaryField& field : want) want_by_key.emplace(field.key, &field);
    std::vector<Difference> differences;
    for (const SummaryField& field : want) {
        const auto other = have_by_key.find(field.key);
        if (other == have_by_key.end()) {
            differences.push_back({field.key, field.value, "(none)", "missing"});
        } else if (const auto note = fieldDifference(field.key, field.value, other->second->value)) {
            differences.push_back({field.key, field.value, other->second->value, *note});
        }
    }
    for (const SummaryField& field : have)
        if (!want_by_key.count(field.key)) differences.push_back({field.key, "(none)", field.value, "new"});
    return differences;
}

std::vector<Difference> compareJsonLines(const std::string& expected, const std::string& got) {
    const std::vector<Line> want = dataLines(expected), have = dataLines(got);
    std::vector<Difference> differences;
    for (std::size_t i = 0; i < std::max(want.size(), have.size()); ++i) {
        const std::string where = "line " + std::to_string(i < want.size() ? want[i].number : have[i].number);
        if (i >= have.size()) {
            differences.push_back({where, want[i].text, "(none)", "missing"});
            continue;
        }
        if (i >= want.size()) {
            differences.push_back({where, "(none)", have[i].text, "new"});
            continue;
        }
        if (want[i].text == have[i].text) continue;
        try {
            compareJson(test::parseJson(want[i].text), test::parseJson(have[i].text), where + " ",
                        differences);
        } catch (const std::runtime_error& error) {
            differences.push_back({where, want[i].text, have[i].text, error.what()});
        }
    }
    return differences;
}

std::string formatDiff(const std::string& case_name, const std::string& expected_path,
                       const std::string& got_path, const std::vector<Difference>& differences,
                       std::size_t limit) {
    std::string text = "--- expected " + expected_path + "\n+++ got      " + got_path + "\n@@ " + case_name +
                       ": " + std::to_string(differences.size()) +
                       (differences.size() == 1 ? " field differs" : " fields differ") + " @@\n";
    for (std::size_t i = 0; i < differences.size() && i < limit; ++i) {
        const Difference& d = differences[i];
        text += "-" + d.field + ": " + d.expected + "\n";
        text += "+" + d.field + ": " + d.got + (d.note.empty() ? "" : "    (" + d.note + ")") + "\n";
    }
    if (differences.size() > limit)
        text += "... and " + std::to_string(differences.size() - limit) + " more\n";
    return text;
}

}  // namespace maghead::regress
