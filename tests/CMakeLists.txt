# Fuzzing (the `fuzz` preset, clang): only the libFuzzer harnesses of tests/fuzz and what they
# link are built in that tree; the unit tests and benchmarks belong to the other presets.
option(NOTEREACH_FUZZ "Build the libFuzzer harnesses of tests/fuzz instead of the tests (clang only)" OFF)
if(NOTEREACH_FUZZ)
  add_subdirectory(fuzz)
  return()
endif()

find_package(GTest REQUIRED)
find_package(benchmark REQUIRED)
include(GoogleTest)

# One test binary per area; every *_test.cc in the folder belongs to it.
function(notereach_test_binary name dir)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/*_test.cc)
  if(NOT sources)
    return()
  endif()
  add_executable(${name} ${sources})
  target_link_libraries(${name} PRIVATE ${ARGN} GTest::gtest GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE
    NOTEREACH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    NOTEREACH_BINARY="$<TARGET_FILE:notereach>")
  notereach_target_options(${name})
  notereach_precompile(${name} <gtest/gtest.h> <Eigen/Dense> <filesystem> <iostream> <algorithm> <functional> <map> <memory> <optional> <random> <sstream> <string> <vector>)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endfunction()

notereach_test_binary(engine_tests engine engine)
notereach_test_binary(sim_tests sim sim)
notereach_test_binary(lab_tests lab lab)
notereach_test_binary(server_tests server server SQLite::SQLite3 OpenSSL::Crypto Boost::headers)
if(TARGET server_tests)
  add_dependencies(server_tests notereach)  # the tests run the binary (NOTEREACH_BINARY)
  # The test client's Beast code, compiled once (the *_test.cc files include only its header).
  target_sources(server_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/server/net_test_client.cc)
  notereach_precompile(server_tests <nlohmann/json.hpp> <chrono> <thread>)
  target_include_directories(server_tests PRIVATE ${PROJECT_SOURCE_DIR}/server/src)
  target_compile_definitions(server_tests PRIVATE BOOST_BEAST_USE_STD_STRING_VIEW BOOST_ASIO_NO_DEPRECATED)
endif()

# Google Benchmark binary (timings live here, not in tests).
file(GLOB bench_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench/*.cc)
if(bench_sources)
  add_executable(notereach_benchmarks ${bench_sources})
  target_link_libraries(notereach_benchmarks PRIVATE server benchmark::benchmark benchmark::benchmark_main)
  notereach_target_options(notereach_benchmarks)
endif()
