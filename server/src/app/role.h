#pragma once
// What a bearer token lets its holder do with one teaching session.

namespace notereach::server::app {

enum class Role { kNone, kObserver, kInstructor };

/// "instructor" or "observer" (as GET /sessions/{id} and the stream's hello show it).
inline const char* RoleName(Role role) { return role == Role::kInstructor ? "instructor" : "observer"; }

}  // namespace notereach::server::app
