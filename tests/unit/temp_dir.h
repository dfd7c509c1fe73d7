// A fresh, empty scratch folder under the test temp dir, for tests that write files.
#pragma once
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

namespace inkray::testing {

inline std::string tempDir(const std::string& name) {
    std::filesystem::path d = std::filesystem::path(::testing::TempDir()) / ("inkray_" + name);
    std::filesystem::remove_all(d);
    std::filesystem::create_directories(d);
    return d.string();
}

}  // namespace inkray::testing
