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

# A hang, not a slow test, should fail: the sanitizer builds run several times slower (their job
# waits are longer by net::testing::kPatience), so their tests get longer too.
if(CMAKE_CXX_FLAGS MATCHES "-fsanitize=(address|thread)")
  set(NOTEREACH_TEST_TIMEOUT 1800)
else()
  set(NOTEREACH_TEST_TIMEOUT 600)
endif()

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
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT ${NOTEREACH_TEST_TIMEOUT})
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

# The slowest tests first, also in a fresh clone (see test_costs.cmake). Appended after every
# gtest_discover_tests call above, so ctest includes it after the discovered tests.
set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES ${CMAKE_CURRENT_SOURCE_DIR}/test_costs.cmake)

# The server's concurrency tests alone, for the tsan stage of scripts/test.sh (which runs only
# these): building every server test under ThreadSanitizer compiled three times the test code it
# ran. Not built by default (the dev and sanitizer stages run them inside server_tests).
set(concurrency_sources server/store_concurrency_test.cc server/net_server_test.cc server/net_websocket_test.cc
                        server/lab_server_test.cc server/jobs_request_test.cc server/jobs_runner_test.cc
                        server/net_test_client.cc)
list(TRANSFORM concurrency_sources PREPEND ${CMAKE_CURRENT_SOURCE_DIR}/)
add_executable(server_concurrency_tests EXCLUDE_FROM_ALL ${concurrency_sources})
target_link_libraries(server_concurrency_tests PRIVATE server SQLite::SQLite3 OpenSSL::Crypto Boost::headers
                                                       GTest::gtest GTest::gtest_main)
target_include_directories(server_concurrency_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/server/src)
target_compile_definitions(server_concurrency_tests PRIVATE
  NOTEREACH_SOURCE_DIR="${PROJECT_SOURCE_DIR}" NOTEREACH_BINARY="$<TARGET_FILE:notereach>"
  BOOST_BEAST_USE_STD_STRING_VIEW BOOST_ASIO_NO_DEPRECATED)
notereach_target_options(server_concurrency_tests)
notereach_precompile(server_concurrency_tests <gtest/gtest.h> <nlohmann/json.hpp> <filesystem> <functional> <map>
                     <memory> <optional> <string> <vector> <chrono> <thread>)
add_dependencies(server_concurrency_tests notereach)

# Google Benchmark binary (timings live here, not in tests).
file(GLOB bench_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench/*.cc)
if(bench_sources)
  add_executable(notereach_benchmarks ${bench_sources})
  target_link_libraries(notereach_benchmarks PRIVATE server benchmark::benchmark benchmark::benchmark_main)
  notereach_target_options(notereach_benchmarks)
endif()

# Scale-out (tests/deploy): the Kubernetes manifests' structure (Debian's python3 with
# python3-yaml), and a real one-node Slurm cluster running a sharded experiment, its merge and a
# cancel from the server (skipped, exit 77, where slurm-wlm/munge are absent or not root).
find_program(NOTEREACH_PYTHON3 NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(NOT NOTEREACH_PYTHON3)
  find_program(NOTEREACH_PYTHON3 python3)
endif()
if(NOTEREACH_PYTHON3)
  add_test(NAME Deploy.KubernetesManifests
           COMMAND ${NOTEREACH_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/deploy/k8s_manifests_test.py ${PROJECT_SOURCE_DIR})
endif()
add_test(NAME Deploy.SlurmSweep
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/deploy/slurm_sweep_test.sh $<TARGET_FILE:notereach>)
set_tests_properties(Deploy.SlurmSweep PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300 RUN_SERIAL TRUE)
