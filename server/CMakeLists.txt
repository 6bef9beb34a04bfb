# server/: joins engine, sim and lab; JSON codecs, CLI, HTTP/WebSocket (Boost.Beast), sqlite store,
# sessions, jobs, auth. One static library per folder of src/, linked one way:
#
#   server_log    log/     structured log lines                      (nothing of ours)
#   server_net    net/     HTTP + WebSocket on Beast, router, limits  → log
#   server_store  store/   sqlite: schema, migrations, tokens         (nothing of ours)
#   server_codec  codec/   JSON codecs, the request-field validator   → engine, sim, lab (run results)
#   server_jobs   jobs/    experiments as child processes or on Slurm → codec, lab
#   server_app    app/     sessions, routes, streams, auth            → net, store, jobs, codec, log, lab
#   server_cli    src/*.cc the CLI, experiments, reports, CSV         → app and all below
#   server        (umbrella: what main.cc and the tests link)
#
# A folder's headers are included as "net/http.h" etc., so server/src cannot be an include
# directory (it would show every folder to every target). Each library instead gets an include
# root of its own in the build tree holding one link to its folder, and sees only its own root and
# those of the libraries it links: an #include "app/..." in net/ does not compile.
function(notereach_server_library name folder)
  cmake_parse_arguments(PARSE_ARGV 2 arg "" "" "PUBLIC;PRIVATE;SOURCES")
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/${folder}/*.cc)
  set(root ${CMAKE_CURRENT_BINARY_DIR}/include/${folder})
  file(MAKE_DIRECTORY ${root})
  file(CREATE_LINK ${CMAKE_CURRENT_SOURCE_DIR}/src/${folder} ${root}/${folder} SYMBOLIC)
  add_library(${name} STATIC ${sources} ${arg_SOURCES})
  target_include_directories(${name} PUBLIC ${root})
  target_link_libraries(${name} PUBLIC ${arg_PUBLIC} PRIVATE ${arg_PRIVATE})
  notereach_target_options(${name})
endfunction()

# Beast's options, the same in every file that includes Beast (net/ and `notereach serve`'s probe).
set(notereach_beast_definitions BOOST_BEAST_USE_STD_STRING_VIEW BOOST_ASIO_NO_DEPRECATED)

notereach_server_library(server_log log PUBLIC nlohmann_json::nlohmann_json)

notereach_server_library(server_net net PUBLIC nlohmann_json::nlohmann_json Threads::Threads
                                        PRIVATE server_log Boost::headers)
target_compile_definitions(server_net PRIVATE ${notereach_beast_definitions})

notereach_server_library(server_store store PUBLIC nlohmann_json::nlohmann_json Threads::Threads
                                            PRIVATE SQLite::SQLite3 OpenSSL::Crypto)

# codec/json_codec.h is the public notereach/server/json_codec.h (the tests and fuzzers include
# it so): that one header is linked into the codec's root, not the whole of server/include.
notereach_server_library(server_codec codec PUBLIC engine sim lab nlohmann_json::nlohmann_json)
file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/include/codec/notereach/server)
file(CREATE_LINK ${CMAKE_CURRENT_SOURCE_DIR}/include/notereach/server/json_codec.h
     ${CMAKE_CURRENT_BINARY_DIR}/include/codec/notereach/server/json_codec.h SYMBOLIC)

notereach_server_library(server_jobs jobs PUBLIC nlohmann_json::nlohmann_json Threads::Threads
                                          PRIVATE server_codec lab)

# The OpenAPI description (server/api/openapi.json) is embedded in the binary (app serves it), as
# bytes: a string literal of its 100 kB is past what compilers must accept (clang warns).
file(READ ${CMAKE_CURRENT_SOURCE_DIR}/api/openapi.json NOTEREACH_OPENAPI_HEX HEX)
string(REGEX REPLACE "([0-9a-f][0-9a-f])" "0x\\1," NOTEREACH_OPENAPI_BYTES "${NOTEREACH_OPENAPI_HEX}")
configure_file(${CMAKE_CURRENT_SOURCE_DIR}/api/openapi_embed.cc.in ${CMAKE_CURRENT_BINARY_DIR}/openapi_embed.cc @ONLY)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/api/openapi.json)
notereach_server_library(server_app app SOURCES ${CMAKE_CURRENT_BINARY_DIR}/openapi_embed.cc
                         PUBLIC server_net server_store server_jobs lab nlohmann_json::nlohmann_json Threads::Threads
                         PRIVATE server_codec server_log)
target_compile_definitions(server_app PRIVATE NOTEREACH_VERSION="${PROJECT_VERSION}")
notereach_precompile(server_app <nlohmann/json.hpp> <functional> <map> <memory> <optional> <string> <vector>)

# What is left at the top of src/: the CLI (`notereach serve`, `experiment`, `world`, ...), the
# experiments' drivers, reports and CSV. Its public headers are server/include/notereach/server.
file(GLOB cli_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cc)
add_library(server_cli STATIC ${cli_sources})
target_include_directories(server_cli PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(server_cli PUBLIC server_codec engine sim lab nlohmann_json::nlohmann_json Threads::Threads
                                 PRIVATE server_app server_net server_log Boost::headers)
target_compile_definitions(server_cli PRIVATE ${notereach_beast_definitions})
notereach_target_options(server_cli)
notereach_precompile(server_cli <Eigen/Dense> <nlohmann/json.hpp> <filesystem> <iostream> <algorithm> <functional> <map> <memory> <optional> <random> <sstream> <string> <vector>)

add_library(server INTERFACE)
add_library(notereach::server ALIAS server)
target_link_libraries(server INTERFACE server_cli server_app server_jobs server_store server_net server_codec server_log)

add_executable(notereach ${CMAKE_CURRENT_SOURCE_DIR}/main.cc)
target_link_libraries(notereach PRIVATE server)
notereach_target_options(notereach)
