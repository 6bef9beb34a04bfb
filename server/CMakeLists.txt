# server/: joins engine, sim and lab; JSON codecs, CLI, HTTP/WebSocket (Boost.Beast), sqlite store,
# sessions, jobs, auth. Sources under src/ (any depth) make one library; main.cc is the binary.
file(GLOB_RECURSE server_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cc)
# The OpenAPI description (server/api/openapi.json) is embedded in the binary.
file(READ ${CMAKE_CURRENT_SOURCE_DIR}/api/openapi.json NOTEREACH_OPENAPI_JSON)
configure_file(${CMAKE_CURRENT_SOURCE_DIR}/api/openapi_embed.cc.in ${CMAKE_CURRENT_BINARY_DIR}/openapi_embed.cc @ONLY)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/api/openapi.json)
add_library(server STATIC ${server_sources} ${CMAKE_CURRENT_BINARY_DIR}/openapi_embed.cc)
add_library(notereach::server ALIAS server)
target_include_directories(server PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
                                  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(server PUBLIC engine sim lab nlohmann_json::nlohmann_json Threads::Threads
                             PRIVATE SQLite::SQLite3 OpenSSL::Crypto Boost::headers)
target_compile_definitions(server PRIVATE BOOST_BEAST_USE_STD_STRING_VIEW BOOST_ASIO_NO_DEPRECATED
                                          NOTEREACH_VERSION="${PROJECT_VERSION}")
notereach_target_options(server)
notereach_precompile(server <Eigen/Dense> <nlohmann/json.hpp> <filesystem> <iostream> <algorithm> <functional> <map> <memory> <optional> <random> <sstream> <string> <vector>)

add_executable(notereach ${CMAKE_CURRENT_SOURCE_DIR}/main.cc)
target_link_libraries(notereach PRIVATE server)
notereach_target_options(notereach)
