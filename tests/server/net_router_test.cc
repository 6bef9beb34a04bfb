#include "net/router.h"

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <stdexcept>

#include "net/http.h"

namespace notereach::server::net {
namespace {

Request Make(std::string method, std::string path) {
  Request request;
  request.method = std::move(method);
  request.path = std::move(path);
  request.target = request.path;
  return request;
}

Response Text(std::string body) {
  Response response;
  response.content_type = "text/plain";
  response.body = std::move(body);
  return response;
}

nlohmann::json Json(const Response& response) { return nlohmann::json::parse(response.body); }

TEST(NetRouterTest, MatchesLiteralAndParameterSegments) {
  Router router;
  router.Add("GET", "/api/v1/health", [](Request&) { return Text("health"); });
  router.Add("POST", "/api/v1/sessions/{id}/explore", [](Request& r) { return Text("explore " + r.params.at("id")); });
  router.Add("GET", "/api/v1/sessions/{id}", [](Request& r) { return Text("session " + r.params.at("id")); });
  router.Add("GET", "/api/v1/sessions/{id}/model/{kind}/samples",
             [](Request& r) { return Text(r.params.at("id") + "/" + r.params.at("kind")); });

  Request health = Make("GET", "/api/v1/health");
  EXPECT_EQ(router.Handle(health).body, "health");
  Request explore = Make("POST", "/api/v1/sessions/abc123/explore");
  int index = -2;
  const Response r = router.Handle(explore, &index);
  EXPECT_EQ(r.status, 200);
  EXPECT_EQ(r.body, "explore abc123");
  EXPECT_EQ(index, 1);
  Request session = Make("GET", "/api/v1/sessions/7");
  EXPECT_EQ(router.Handle(session).body, "session 7");
  EXPECT_EQ(session.params.at("id"), "7");
  Request two = Make("GET", "/api/v1/sessions/s1/model/instrument/samples");
  EXPECT_EQ(router.Handle(two).body, "s1/instrument");
}

TEST(NetRouterTest, ParameterNeedsANonEmptySegmentAndSegmentCountsMustAgree) {
  Router router;
  router.Add("GET", "/api/v1/sessions/{id}", [](Request&) { return Text("x"); });
  for (const char* path : {"/api/v1/sessions/", "/api/v1/sessions", "/api/v1/sessions/1/extra", "/api/v1/sessions//",
                           "/api/v2/sessions/1", "/api/v1/health/"}) {
    Request request = Make("GET", path);
    int index = 5;
    const Response response = router.Handle(request, &index);
    EXPECT_EQ(response.status, 404) << path;
    EXPECT_EQ(response.content_type, "application/problem+json") << path;
    EXPECT_EQ(index, -1) << path;
  }
}

TEST(NetRouterTest, WrongMethodGives405WithAllow) {
  Router router;
  router.Add("GET", "/api/v1/sessions/{id}", [](Request&) { return Text("get"); });
  router.Add("DELETE", "/api/v1/sessions/{id}", [](Request&) { return Text("delete"); });
  Request request = Make("PUT", "/api/v1/sessions/1");
  const Response response = router.Handle(request);
  EXPECT_EQ(response.status, 405);
  const nlohmann::json body = Json(response);
  EXPECT_EQ(body["status"], 405);
  EXPECT_EQ(body["title"], "Method Not Allowed");
  ASSERT_EQ(response.headers.size(), 1u);
  EXPECT_EQ(response.headers[0].first, "Allow");
  EXPECT_EQ(response.headers[0].second, "DELETE, GET, HEAD");
}

TEST(NetRouterTest, HeadUsesTheGetRoute) {
  Router router;
  router.Add("GET", "/api/v1/health", [](Request&) { return Text("ok"); });
  Request request = Make("HEAD", "/api/v1/health");
  EXPECT_EQ(router.Handle(request).status, 200);
}

TEST(NetRouterTest, HttpErrorBecomesItsProblem) {
  Router router;
  router.Add("POST", "/api/v1/sessions", [](Request&) -> Response {
    throw HttpError(422, "Unprocessable Content", "layout must be \"unimodal\" or \"multimodal\"");
  });
  Request request = Make("POST", "/api/v1/sessions");
  const Response response = router.Handle(request);
  EXPECT_EQ(response.status, 422);
  EXPECT_EQ(response.content_type, "application/problem+json");
  const nlohmann::json body = Json(response);
  EXPECT_EQ(body["type"], "about:blank");
  EXPECT_EQ(body["title"], "Unprocessable Content");
  EXPECT_EQ(body["status"], 422);
  EXPECT_EQ(body["detail"], "layout must be \"unimodal\" or \"multimodal\"");
}

TEST(NetRouterTest, OtherExceptionsBecomeAGeneric500) {
  Router router;
  router.Add("GET", "/api/v1/boom", [](Request&) -> Response { throw std::logic_error("secret internals"); });
  router.Add("GET", "/api/v1/int", [](Request&) -> Response { throw 42; });
  for (const char* path : {"/api/v1/boom", "/api/v1/int"}) {
    Request request = Make("GET", path);
    Response response;
    EXPECT_NO_THROW(response = router.Handle(request));
    EXPECT_EQ(response.status, 500);
    EXPECT_EQ(response.body.find("secret"), std::string::npos);
    EXPECT_EQ(Json(response)["status"], 500);
  }
}

TEST(NetRouterTest, RoutesListsEveryRouteInOrder) {
  Router router;
  router.Add("GET", "/api/v1/health", [](Request&) { return Text(""); });
  router.Add("POST", "/api/v1/sessions", [](Request&) { return Text(""); });
  const auto routes = router.routes();
  ASSERT_EQ(routes.size(), 2u);
  EXPECT_EQ(routes[0], std::make_pair(std::string("GET"), std::string("/api/v1/health")));
  EXPECT_EQ(routes[1], std::make_pair(std::string("POST"), std::string("/api/v1/sessions")));
}

TEST(NetRouterTest, RejectsBadPatterns) {
  Router router;
  const Handler h = [](Request&) { return Text(""); };
  EXPECT_THROW(router.Add("GET", "api/v1", h), std::invalid_argument);
  EXPECT_THROW(router.Add("GET", "/api/{}", h), std::invalid_argument);
  EXPECT_THROW(router.Add("GET", "/api/{id}/{id}", h), std::invalid_argument);
  EXPECT_THROW(router.Add("GET", "/api/x{id}", h), std::invalid_argument);
  router.Add("GET", "/api/{id}", h);
  EXPECT_THROW(router.Add("GET", "/api/{id}", h), std::invalid_argument);
  EXPECT_NO_THROW(router.Add("POST", "/api/{id}", h));
}

TEST(NetHttpTest, ProblemIsRfc9457Json) {
  const Response response = Problem(409, "Conflict", "already \xff running", "/problems/busy");
  EXPECT_EQ(response.status, 409);
  EXPECT_EQ(response.content_type, "application/problem+json");
  const nlohmann::json body = Json(response);
  EXPECT_EQ(body["type"], "/problems/busy");
  EXPECT_EQ(body["status"], 409);
  EXPECT_EQ(body["title"], "Conflict");
  EXPECT_TRUE(body["detail"].is_string());  // invalid UTF-8 replaced, not thrown
}

TEST(NetHttpTest, ParseTargetDecodesPathAndQuery) {
  std::string path;
  std::map<std::string, std::string> query;
  ASSERT_TRUE(ParseTarget("/api/v1/a%20b/samples?cursor=10&limit=5&q=x+y%21&limit=7&flag", path, query));
  EXPECT_EQ(path, "/api/v1/a b/samples");
  EXPECT_EQ(query.at("cursor"), "10");
  EXPECT_EQ(query.at("limit"), "7");  // last wins
  EXPECT_EQ(query.at("q"), "x y!");
  EXPECT_EQ(query.at("flag"), "");
  for (const char* bad : {"/a%", "/a%4", "/a%zz", "/a?x=%g1", "relative", "", "/a%2fb", "/a%2Fb", "/a%5cb", "/a\\b",
                          "/a%00b"}) {
    EXPECT_FALSE(ParseTarget(bad, path, query)) << bad;
  }
}

}  // namespace
}  // namespace notereach::server::net
