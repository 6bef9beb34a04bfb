# server/: joins engine and sim; JSON codecs, CLI, (later) HTTP/WebSocket and sqlite.
find_package(nlohmann_json 3.11 REQUIRED)

file(GLOB server_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cc)
add_library(server STATIC ${server_sources})
add_library(notereach::server ALIAS server)
target_include_directories(server PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(server PUBLIC engine sim lab nlohmann_json::nlohmann_json Threads::Threads)
notereach_target_options(server)

add_executable(notereach ${CMAKE_CURRENT_SOURCE_DIR}/main.cc)
target_link_libraries(notereach PRIVATE server)
notereach_target_options(notereach)
