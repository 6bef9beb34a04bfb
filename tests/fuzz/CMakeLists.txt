# libFuzzer harnesses (docs: scripts/fuzz.sh, README "Fuzzing"). Built by the `fuzz` preset only:
# clang, every notereach target compiled with -fsanitize=fuzzer-no-link,address,undefined (the
# preset's CMAKE_CXX_FLAGS) so libFuzzer sees their coverage; each harness links libFuzzer's main.
#   fuzz_wav     sim::DecodeWav on raw bytes
#   fuzz_layout  ParseJson + DecodeLayout (+ EncodeLayout round trip)
#   fuzz_model   ParseJson + DecodeModel / DecodeMixture (+ Encode round trips, density queries)
#   fuzz_http    raw bytes on a TCP connection to a real LabServer (Beast parser → router → app)
#   fuzz_ws      WebSocket text commands (and raw frames) to a real LabServer's stream
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "NOTEREACH_FUZZ needs clang (libFuzzer): use the `fuzz` preset")
endif()

function(notereach_fuzz_target name)
  add_executable(${name} ${ARGN})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  notereach_target_options(${name})
  set_property(GLOBAL APPEND PROPERTY NOTEREACH_FUZZ_TARGETS ${name})
endfunction()

# The decoders' harnesses compile just the sources they exercise (not the whole engine, sim and
# server libraries), so they build in a minute and their coverage counts only that code.
notereach_fuzz_target(fuzz_wav fuzz_wav.cc ${PROJECT_SOURCE_DIR}/sim/src/wav.cc)
target_include_directories(fuzz_wav PRIVATE ${PROJECT_SOURCE_DIR}/sim/include)

# json_codec.cc needs, from engine and sim, only the Gaussians, the incremental model (and the
# robust spread its scale from data uses) and the keyboard layouts.
add_library(fuzz_codec STATIC
  ${PROJECT_SOURCE_DIR}/server/src/codec/json_codec.cc
  ${PROJECT_SOURCE_DIR}/engine/src/gaussian_mixture.cc
  ${PROJECT_SOURCE_DIR}/engine/src/incremental_gmm.cc
  ${PROJECT_SOURCE_DIR}/engine/src/special_functions.cc
  ${PROJECT_SOURCE_DIR}/engine/src/statistics.cc
  ${PROJECT_SOURCE_DIR}/sim/src/keyboard.cc)
target_include_directories(fuzz_codec PUBLIC ${PROJECT_SOURCE_DIR}/server/include ${PROJECT_SOURCE_DIR}/engine/include
                                             ${PROJECT_SOURCE_DIR}/sim/include)
target_link_libraries(fuzz_codec PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json)
notereach_target_options(fuzz_codec)
foreach(t fuzz_layout fuzz_model)
  notereach_fuzz_target(${t} ${t}.cc)
  target_link_libraries(${t} PRIVATE fuzz_codec)
endforeach()

# The lab server's harnesses need app/ (LabServer) and what it links, not the CLI (server_cli, a
# minute of this tree's build, of which they used nothing).
foreach(t fuzz_http fuzz_ws)
  notereach_fuzz_target(${t} ${t}.cc fuzz_server.cc)
  target_include_directories(${t} PRIVATE ${PROJECT_SOURCE_DIR}/server/src ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(${t} PRIVATE server_app server_codec server_log SQLite::SQLite3 OpenSSL::Crypto Boost::headers)
  target_compile_definitions(${t} PRIVATE BOOST_BEAST_USE_STD_STRING_VIEW BOOST_ASIO_NO_DEPRECATED)
endforeach()

get_property(fuzz_targets GLOBAL PROPERTY NOTEREACH_FUZZ_TARGETS)
add_custom_target(fuzz_all DEPENDS ${fuzz_targets})
