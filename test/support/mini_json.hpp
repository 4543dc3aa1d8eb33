#pragma once
// A small JSON reader for the tests: enough to check maghead-dump's lines independently of the
// code that wrote them. Numbers keep their text; strings support the escapes the dump writes.

#include <cstdlib>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace maghead::test {

struct JsonValue {
    enum class Kind { Null, Bool, Number, String, Array, Object } kind = Kind::Null;
    bool boolean = false;
    std::string text;  ///< number text or string value
    std::vector<JsonValue> array;
    std::vector<std::pair<std::string, JsonValue>> object;  ///< in the order written

    double number() const {
        if (kind != Kind::Number) throw std::runtime_error("not a number: " + text);
        return std::strtod(text.c_str(), nullptr);
    }
    const JsonValue* find(const std::string& key) const {
        for (const auto& [k, v] : object)
            if (k == key) return &v;
        return nullptr;
    }
    const JsonValue& at(const std::string& key) const {
        const JsonValue* v = find(key);
        if (!v) throw std::runtime_error("missing key " + key);
        return *v;
    }
};

class JsonParser {
public:
    explicit JsonParser(const std::string& text) : s_(text) {}
    JsonValue parse() {
        JsonValue v = value();
        skip();
        if (pos_ != s_.size()) fail("trailing characters");
        return v;
    }

private:
    [[noreturn]] void fail(const std::string& what) {
        throw std::runtime_error("JSON: " + what + " at " + std::to_string(pos_) + " in " + s_);
    }
    void skip() {
        while (pos_ < s_.size() &&
               (s_[pos_] == ' ' || s_[pos_] == '\t' || s_[pos_] == '\n' || s_[pos_] == '\r'))
            ++pos_;
    }
    bool eat(char c) {
        skip();
        if (pos_ < s_.size() && s_[pos_] == c) {
            ++pos_;
            return true;
        }
        return false;
    }
    void expect(char c) {
        if (!eat(c)) fail(std::string("expected ") + c);
    }
    std::string string() {
        expect('"');
        std::string out;
        while (pos_ < s_.size() && s_[pos_] != '"') {
            char c = s_[pos_++];
            if (c == '\\') {
                if (pos_ >= s_.size()) fail("bad escape");
                const char e = s_[pos_++];
                if (e == 'u') {
                    out += static_cast<char>(std::stoi(s_.substr(pos_, 4), nullptr, 16));
                    pos_ += 4;
                } else {
                    out += e;
                }
            } else {
                out += c;
            }
        }
        expect('"');
        return out;
    }
    JsonValue value() {
        skip();
        if (pos_ >= s_.size()) fail("unexpected end");
        JsonValue v;
        const char c = s_[pos_];
        if (c == '{') {
            ++pos_;
            v.kind = JsonValue::Kind::Object;
            if (eat('}')) return v;
            do {
                skip();
                std::string key = string();
                expect(':');
                v.object.emplace_back(std::move(key), value());
            } while (eat(','));
            expect('}');
        } else if (c == '[') {
            ++pos_;
            v.kind = JsonValue::Kind::Array;
            if (eat(']')) return v;
            do v.array.push_back(value());
            while (eat(','));
            expect(']');
        } else if (c == '"') {
            v.kind = JsonValue::Kind::String;
            v.text = string();
        } else if (s_.compare(pos_, 4, "null") == 0) {
            pos_ += 4;
        } else if (s_.compare(pos_, 4, "true") == 0 || s_.compare(pos_, 5, "false") == 0) {
            v.kind = JsonValue::Kind::Bool;
            v.boolean = s_[pos_] == 't';
            pos_ += v.boolean ? 4 : 5;
        } else {
            const std::size_t start = pos_;
            while (pos_ < s_.size() && std::string("+-0123456789.eE").find(s_[pos_]) != std::string::npos)
                ++pos_;
            if (pos_ == start) fail("unexpected character");
            v.kind = JsonValue::Kind::Number;
            v.text = s_.substr(start, pos_ - start);
        }
        return v;
    }

    const std::string& s_;
    std::size_t pos_ = 0;
};

inline JsonValue parseJson(const std::string& text) {
    return JsonParser(text).parse();
}

}  // namespace maghead::test
