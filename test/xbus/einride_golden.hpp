#pragma once
// Reader for einride/xsens-go's golden text format (data/xsens/*/output.golden):
// messages separated by blank lines; each item is a "Name(Options):" line followed by indented
// "  value" or "  Key:value" lines.

#include <cctype>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace maghead::xbus::test {

struct GoldenItem {
    std::string name;     ///< "Acceleration"
    std::string options;  ///< "Float32" or "EastNorthUp,Float32" (empty if none)
    std::vector<std::pair<std::string, std::string>> fields;  ///< key empty for a bare value
};
using GoldenMessage = std::vector<GoldenItem>;

inline std::vector<GoldenMessage> readGolden(const std::string& path) {
    std::ifstream in(path);
    if (!in) throw std::runtime_error("cannot open " + path);
    std::vector<GoldenMessage> messages;
    GoldenMessage current;
    std::string line;
    while (std::getline(in, line)) {
        if (line.empty()) {
            if (!current.empty()) messages.push_back(std::move(current));
            current.clear();
            continue;
        }
        if (line.rfind("  ", 0) == 0) {
            if (current.empty()) throw std::runtime_error("value before any item in " + path + ": " + line);
            const std::string value = line.substr(2);
            const auto colon = value.find(':');
            // A bare value may contain colons itself (a timestamp); keys are letters and digits.
            bool keyed = colon != std::string::npos && colon > 0;
            for (std::size_t i = 0; keyed && i < colon; ++i)
                keyed = std::isalnum(static_cast<unsigned char>(value[i]));
            if (keyed) {
                current.back().fields.emplace_back(value.substr(0, colon), value.substr(colon + 1));
            } else {
                current.back().fields.emplace_back("", value);
            }
            continue;
        }
        if (line.back() != ':') throw std::runtime_error("unexpected line in " + path + ": " + line);
        GoldenItem item;
        const std::string head = line.substr(0, line.size() - 1);
        const auto open = head.find('(');
        if (open == std::string::npos) {
            item.name = head;
        } else {
            item.name = head.substr(0, open);
            item.options = head.substr(open + 1, head.size() - open - 2);
        }
        current.push_back(std::move(item));
    }
    if (!current.empty()) messages.push_back(std::move(current));
    return messages;
}

inline std::vector<unsigned char> readBinary(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw std::runtime_error("cannot open " + path);
    std::ostringstream bytes;
    bytes << in.rdbuf();
    const std::string s = bytes.str();
    return {s.begin(), s.end()};
}

}  // namespace maghead::xbus::test
