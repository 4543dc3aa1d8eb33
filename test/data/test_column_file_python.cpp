// The Python reader (tools/data/colfile.py, which make eval uses) decodes data/broad to the same
// values as the CSVs had: its digest of each column file against broad_digests.hpp.
#include <catch2/catch.hpp>
#include <cstdio>
#include <string>

#include "broad_digests.hpp"
#include "child_process.hpp"

TEST_CASE("colfile.py digest: the Python reader gives the CSVs' rows and CRC-32 for data/broad",
          "[data][broad][python]") {
    std::vector<std::string> argv{"/usr/bin/env", "python3",
                                  std::string(MAGHEAD_SOURCE_DIR) + "/tools/data/colfile.py", "digest"};
    for (const auto& expected : maghead::test::kBroadDigests)
        argv.push_back(std::string(MAGHEAD_DATA_DIR) + "/broad/" + expected.trial + ".cols.xz");
    const auto result = maghead::test::runToEnd(argv, {}, std::chrono::minutes(5));
    INFO(result.out << result.err);
    REQUIRE(result.exit_code == 0);
    for (const auto& expected : maghead::test::kBroadDigests) {
        char line[200];
        std::snprintf(line, sizeof line, "%s.cols.xz %zu %08x\n", expected.trial, expected.rows,
                      static_cast<unsigned>(expected.crc32));
        INFO(line);
        CHECK(result.out.find(line) != std::string::npos);
    }
}
