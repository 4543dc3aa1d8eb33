#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <initializer_list>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace maghead::settings {

/// The one command-line parser of magheadd, the tools and the test programs: "--name VALUE",
/// "--name=VALUE", flags and positional arguments. Each option writes into a variable the
/// program owns; the first problem is kept as one clear line. A name may be registered twice
/// for the same variable ("-c" beside "--config").
class CommandLine {
public:
    void flag(std::string_view name, bool* target);
    void text(std::string_view name, std::string* target);
    /// Empty unless given: for values that override a configuration file.
    void text(std::string_view name, std::optional<std::string>* target);
    /// One of `choices`, written as given.
    void choice(std::string_view name, std::string* target, std::initializer_list<std::string_view> choices);
    /// One of the words of `names`, stored as the value it names: the words a program also takes
    /// elsewhere (a configuration key) come from one table.
    template <typename Value>
    void choice(std::string_view name, std::optional<Value>* target,
                const std::vector<std::pair<std::string, Value>>& names) {
        std::vector<std::string> words;
        for (const auto& [word, value] : names) words.push_back(word);
        add(name, [name = std::string(name), target, names, words](std::string_view value) {
            for (const auto& [word, named] : names) {
                if (value == word) {
                    *target = named;
                    return std::string();
                }
            }
            return notOneOf(name, value, words);
        });
    }
    /// A finite number within [min, max].
    void number(std::string_view name, double* target, double min, double max);
    void number(std::string_view name, std::optional<double>* target, double min, double max);
    /// A whole number within [min, max].
    void integer(std::string_view name, long* target, long min, long max);
    /// An integer in hexadecimal, with or without 0x (an Xsens device id). Empty unless given.
    void hex(std::string_view name, std::optional<std::uint64_t>* target);
    /// The same, 0 refused: the id of a device on the bus (0 stands for "any" in commands).
    void deviceId(std::string_view name, std::optional<std::uint64_t>* target);
    /// --version, and --help or -h, as every program takes them.
    void versionAndHelp(bool* version, bool* help);
    /// Arguments that are not options ("-" is one) are appended to `target`, at most max_count
    /// of them; without this call any is an error.
    void positional(std::vector<std::string>* target, std::size_t max_count = SIZE_MAX);

    /// Parses argv; false with error() set on an unknown option, a missing or bad value.
    bool parse(int argc, const char* const* argv);
    const std::string& error() const { return error_; }

private:
    /// Takes a value: the problem with it, empty when it was taken.
    using Accept = std::function<std::string(std::string_view value)>;
    struct Option {
        std::string name;
        bool* flag = nullptr;  ///< a flag's variable; else `accept` takes a value
        Accept accept;
    };
    void add(std::string_view name, Accept accept);
    void addHex(std::string_view name, std::optional<std::uint64_t>* target, bool zero_allowed);
    static std::string notOneOf(const std::string& name, std::string_view value,
                                const std::vector<std::string>& words);

    std::vector<Option> options_;
    std::vector<std::string>* positional_ = nullptr;
    std::size_t max_positional_ = 0;
    std::string error_;
};

}  // namespace maghead::settings
