#pragma once

#include <cstdio>
#include <cstdlib>

/// Aborts loudly when an internal invariant fails: a bug, not a bad argument.
#define NR_DEMAND(cond)                                                              \
  do {                                                                               \
    if (!(cond)) {                                                                   \
      std::fprintf(stderr, "%s:%d: invariant failed: %s\n", __FILE__, __LINE__, #cond); \
      std::abort();                                                                  \
    }                                                                                \
  } while (false)
