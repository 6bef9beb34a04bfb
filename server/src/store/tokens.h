#pragma once

// Secrets and identifiers for sessions: tokens are random, stored only as their SHA-256, and
// compared in constant time.

#include <cstddef>
#include <string>
#include <string_view>

namespace notereach::server::store {

/// Bytes of OS randomness in a token (256 bits; the contract asks for ≥ 128).
inline constexpr std::size_t kTokenBytes = 32;
/// Characters of a token: base64url of kTokenBytes without padding, ⌈32·4/3⌉ = 43.
inline constexpr std::size_t kTokenChars = (kTokenBytes * 4 + 2) / 3;
/// Bytes of OS randomness in an id (64 bits), printed as 16 lowercase hex characters.
inline constexpr std::size_t kIdBytes = 8;

/// Fills `out[0..n)` with bytes from the OS (getrandom(2), retried on EINTR and short reads).
/// Throws std::system_error if the OS has no randomness to give.
void OsRandomBytes(void* out, std::size_t n);

/// base64url (RFC 4648 §5: A–Z a–z 0–9 - _) of `bytes`, without padding.
std::string Base64UrlEncode(std::string_view bytes);

/// A fresh bearer token: kTokenBytes from the OS, base64url (RFC 4648 §5) without padding.
std::string NewToken();
/// A fresh id for sessions and experiments: kIdBytes from the OS as lowercase hex.
std::string NewId();
/// SHA-256 of `bytes` (libcrypto EVP) as 64 lowercase hex characters.
std::string Sha256Hex(std::string_view bytes);
/// What is stored for a token: Sha256Hex(token).
std::string HashToken(std::string_view token);
/// Equality whose time depends on the lengths only, never on where the bytes differ.
bool ConstantTimeEqual(std::string_view a, std::string_view b);
/// ConstantTimeEqual(HashToken(token), stored_hash).
bool TokenMatchesHash(std::string_view token, std::string_view stored_hash);

}  // namespace notereach::server::store
