#include "readme_recipe.hpp"

#include <fstream>
#include <sstream>

#include "child_process.hpp"

namespace maghead::test {
namespace {

// sh's word splitting for what recipes use: blanks, '...' and "..." (no escapes inside).
std::vector<std::string> splitWords(const std::string& line) {
    std::vector<std::string> words;
    std::string word;
    bool in_word = false;
    for (std::size_t i = 0; i < line.size(); ++i) {
        const char c = line[i];
        if (c == '\'' || c == '"') {
            const std::size_t close = line.find(c, i + 1);
            word += line.substr(i + 1, close - i - 1);
            i = close == std::string::npos ? line.size() : close;
            in_word = true;
        } else if (c == ' ' || c == '\t') {
            if (in_word) words.push_back(word);
            word.clear();
            in_word = false;
        } else {
            word += c;
            in_word = true;
        }
    }
    if (in_word) words.push_back(word);
    return words;
}

RecipeCommand commandOf(const std::string& line, const std::string& source_dir) {
    RecipeCommand command;
    command.line = line;
    command.argv = splitWords(line);
    if (!command.argv.empty() && command.argv.back() == "&") {
        command.background = true;
        command.argv.pop_back();
    }
    if (command.argv.empty()) return command;
    std::string& program = command.argv.front();
    if (program.rfind("build/bin/", 0) == 0)
        program = binPath(program.substr(10));
    else if (program.find('/') == std::string::npos)
        program = "/usr/bin/" + program;
    for (std::size_t i = 1; i < command.argv.size(); ++i)
        if (command.argv[i].rfind("config/", 0) == 0) command.argv[i] = source_dir + "/" + command.argv[i];
    return command;
}

}  // namespace

std::vector<RecipeCommand> readmeRecipe(const std::string& source_dir, const std::string& heading) {
    std::ifstream readme(source_dir + "/README.md");
    std::string line;
    while (std::getline(readme, line) && line != heading) {
    }
    std::vector<RecipeCommand> commands;
    std::string pending;
    bool in_block = false;
    while (std::getline(readme, line)) {
        const bool code = line.rfind("    ", 0) == 0;
        if (!code) {
            if (in_block && !line.empty()) break;  // the block has ended
            continue;
        }
        in_block = true;
        std::string text = line.substr(line.find_first_not_of(' '));
        if (text.rfind('#', 0) == 0) continue;
        if (!text.empty() && text.back() == '\\') {
            text.pop_back();
            pending += text + " ";
            continue;
        }
        commands.push_back(commandOf(pending + text, source_dir));
        pending.clear();
    }
    return commands;
}

}  // namespace maghead::test
