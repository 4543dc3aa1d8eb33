#pragma once

// The README's recipes as the tests run them: the commands of the indented code block under a
// heading, split into arguments as sh would, so that a test runs what a user copies and the
// README cannot drift from what works.

#include <string>
#include <vector>

namespace maghead::test {

struct RecipeCommand {
    std::vector<std::string> argv;  ///< argv[0] resolved: build/bin/X into ours, others into /usr/bin
    bool background = false;        ///< the line ended in '&'
    std::string line;               ///< the command as written (continuations joined), for sh -c
};

/// The commands of the first code block after the line `heading` in README.md (in `source_dir`):
/// backslash-newline joins lines, '#' lines are comments, single and double quotes group,
/// paths under config/ resolve into `source_dir`. Empty when there is no such block.
std::vector<RecipeCommand> readmeRecipe(const std::string& source_dir, const std::string& heading);

}  // namespace maghead::test
