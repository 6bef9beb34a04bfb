# lab/: joins a simulated world (sim) and the learning engine (engine): perception's bag of
# features, learning sessions, evaluation. No JSON, no SQL, no network (ARCHITECTURE.md §2).
file(GLOB lab_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cc)
if(NOT lab_sources)
  message(FATAL_ERROR "lab/src has no sources")
endif()
add_library(lab STATIC ${lab_sources})
add_library(notereach::lab ALIAS lab)
target_include_directories(lab PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(lab PUBLIC engine sim Threads::Threads)
notereach_target_options(lab)
notereach_precompile(lab <Eigen/Dense> <algorithm> <functional> <map> <memory> <optional> <random> <sstream> <string> <vector>)
