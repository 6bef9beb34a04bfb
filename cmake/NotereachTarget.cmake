# Warnings and tuning shared by every notereach target. Third-party headers
# are included as SYSTEM so their warnings never fail our build.
function(notereach_target_options target)
  target_compile_options(${target} PRIVATE
    -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion -Wno-missing-field-initializers
    -Wnon-virtual-dtor -Wold-style-cast -Woverloaded-virtual)
  # GCC 12 reports false -Wrestrict overlaps in std::string concatenation at -O3 (GCC bug 105329).
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
    target_compile_options(${target} PRIVATE -Wno-restrict)
  endif()
  if(NOTEREACH_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
  if(NOTEREACH_NATIVE)
    target_compile_options(${target} PRIVATE -march=native)
    # With AVX-512, GCC 12 reports -Wmaybe-uninitialized, -Wuninitialized and -Warray-bounds inside
    # Eigen's packet code and GCC's own AVX-512 intrinsics once they are inlined into our functions
    # (199 in gaussian_mixture.cc alone, ~1 400 in a release build; -isystem does not silence a
    # warning found after inlining). False positives there: silenced for native builds only; the
    # dev preset (no -march=native, -Werror) keeps these warnings for our own code.
    if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
      target_compile_options(${target} PRIVATE -Wno-maybe-uninitialized -Wno-uninitialized -Wno-array-bounds)
    endif()
  endif()
endfunction()

# Precompiles the heavy third-party and standard headers a target's files include (Eigen,
# nlohmann-json, GoogleTest...): each file of the target then skips parsing them. Only headers
# the target already uses are listed (the folder rules of ARCHITECTURE.md still hold); the files
# keep their own #includes. NOTEREACH_PCH=OFF turns it off.
function(notereach_precompile target)
  if(NOTEREACH_PCH)
    target_precompile_headers(${target} PRIVATE ${ARGN})
  endif()
endfunction()
