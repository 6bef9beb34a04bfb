#include "store/tokens.h"

#include <gtest/gtest.h>

#include <set>
#include <string>

namespace notereach::server::store {
namespace {

constexpr char kAlphabet[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-_";

// Inverse of base64url without padding, for checking what NewToken encodes.
std::string DecodeBase64Url(const std::string& text) {
  const std::string alphabet(kAlphabet);
  std::string out;
  unsigned buffer = 0;
  int bits = 0;
  for (const char c : text) {
    const auto v = alphabet.find(c);
    if (v == std::string::npos) ADD_FAILURE() << "not base64url: " << c;
    buffer = (buffer << 6) | static_cast<unsigned>(v);
    bits += 6;
    if (bits >= 8) {
      bits -= 8;
      out.push_back(static_cast<char>((buffer >> bits) & 0xff));
    }
  }
  EXPECT_EQ(buffer & ((1u << bits) - 1), 0u) << "non-zero padding bits";
  return out;
}

TEST(TokensTest, Base64UrlMatchesRfc4648Vectors) {
  EXPECT_EQ(Base64UrlEncode(""), "");
  EXPECT_EQ(Base64UrlEncode("f"), "Zg");
  EXPECT_EQ(Base64UrlEncode("fo"), "Zm8");
  EXPECT_EQ(Base64UrlEncode("foo"), "Zm9v");
  EXPECT_EQ(Base64UrlEncode("foob"), "Zm9vYg");
  EXPECT_EQ(Base64UrlEncode("fooba"), "Zm9vYmE");
  EXPECT_EQ(Base64UrlEncode("foobar"), "Zm9vYmFy");
  EXPECT_EQ(Base64UrlEncode("\xfb\xff\xbf"), "-_-_");  // the two URL-safe characters
  EXPECT_EQ(Base64UrlEncode(std::string("\0\0\0", 3)), "AAAA");
}

TEST(TokensTest, NewTokenIs32RandomBytesInBase64Url) {
  std::set<std::string> seen;
  std::set<char> chars;
  for (int i = 0; i < 1000; ++i) {
    const std::string token = NewToken();
    ASSERT_EQ(token.size(), kTokenChars);
    ASSERT_EQ(token.size(), 43u);
    for (const char c : token) {
      ASSERT_NE(std::string(kAlphabet).find(c), std::string::npos) << token;
      chars.insert(c);
    }
    EXPECT_EQ(DecodeBase64Url(token).size(), kTokenBytes);
    // 256 bits in 43 characters: the last carries 4 bits and 2 zero bits of padding.
    EXPECT_NE(std::string("AEIMQUYcgkosw048").find(token.back()), std::string::npos) << token;
    seen.insert(token);
  }
  EXPECT_EQ(seen.size(), 1000u);
  EXPECT_EQ(chars.size(), 64u) << "43000 random characters use the whole alphabet";
}

TEST(TokensTest, NewIdIs16LowercaseHexAndDistinct) {
  std::set<std::string> seen;
  std::set<char> chars;
  for (int i = 0; i < 1000; ++i) {
    const std::string id = NewId();
    ASSERT_EQ(id.size(), 16u);
    for (const char c : id) {
      ASSERT_TRUE((c >= '0' && c <= '9') || (c >= 'a' && c <= 'f')) << id;
      chars.insert(c);
    }
    seen.insert(id);
  }
  EXPECT_EQ(seen.size(), 1000u);
  EXPECT_EQ(chars.size(), 16u);
}

TEST(TokensTest, HashTokenIsSha256Hex) {
  // FIPS 180-2 test vectors.
  EXPECT_EQ(HashToken("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(HashToken(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(HashToken("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  const std::string million_a(1000000, 'a');
  EXPECT_EQ(Sha256Hex(million_a),
            "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
  EXPECT_NE(HashToken("abc"), HashToken(std::string("abc\0", 4)));
}

TEST(TokensTest, ConstantTimeEqual) {
  EXPECT_TRUE(ConstantTimeEqual("", ""));
  EXPECT_TRUE(ConstantTimeEqual("secret", "secret"));
  EXPECT_FALSE(ConstantTimeEqual("secret", "Secret"));   // first byte
  EXPECT_FALSE(ConstantTimeEqual("secret", "secreT"));   // last byte
  EXPECT_FALSE(ConstantTimeEqual("secret", "secret!"));  // length
  EXPECT_FALSE(ConstantTimeEqual("secret", ""));
  EXPECT_FALSE(ConstantTimeEqual(std::string("a\0b", 3), std::string("a\0c", 3)));
  EXPECT_TRUE(ConstantTimeEqual(std::string("a\0b", 3), std::string("a\0b", 3)));
}

TEST(TokensTest, TokenMatchesItsHashOnly) {
  const std::string token = NewToken();
  const std::string stored = HashToken(token);
  EXPECT_TRUE(TokenMatchesHash(token, stored));
  EXPECT_FALSE(TokenMatchesHash(NewToken(), stored));
  EXPECT_FALSE(TokenMatchesHash(stored, stored));  // the hash is not a token
  EXPECT_FALSE(TokenMatchesHash(token, token));
}

}  // namespace
}  // namespace notereach::server::store
