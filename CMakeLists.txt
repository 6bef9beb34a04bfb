cmake_minimum_required(VERSION 3.25)
project(notereach VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(NOTEREACH_WERROR "Treat warnings as errors on notereach targets" OFF)
option(NOTEREACH_NATIVE "Tune for the build machine's CPU (-march=native)" OFF)
option(NOTEREACH_BUILD_TESTS "Build the tests and benchmarks" ON)
# Off by default: GCC 12 at -O2 reports -Warray-bounds inside libstdc++ once its headers come
# from a precompiled header (they are no longer treated as system headers); the sanitizer presets
# (-O1) turn it on.
option(NOTEREACH_PCH "Precompile heavy headers (Eigen, nlohmann-json, GoogleTest)" OFF)
# Unity build: each target's files compiled in batches of 8, so Eigen, Beast and nlohmann-json are
# parsed and instantiated once per batch, not per file (the release binary: 7.0 → 3.4 min of
# CPU). Files keep their own includes; helpers a folder shares live once in its src/internal.h
# (tests: in their *_test_util.h). The numbers are the same (no -ffast-math, no FP contraction in
# ISO C++ mode): experiments' CSVs are byte-identical either way.
option(NOTEREACH_UNITY "Unity build (batches of 8 files per target)" ON)
set(CMAKE_UNITY_BUILD_BATCH_SIZE 8)

include(cmake/NotereachTarget.cmake)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Threads REQUIRED)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(OpenSSL REQUIRED)     # libcrypto: SHA-256 of session tokens
find_package(Boost 1.74 REQUIRED)  # header-only Beast + Asio

set(CMAKE_UNITY_BUILD ${NOTEREACH_UNITY})
add_subdirectory(engine)
add_subdirectory(sim)
add_subdirectory(lab)
add_subdirectory(server)

if(NOTEREACH_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
