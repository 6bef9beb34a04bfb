// The notereach executable: every subcommand is dispatched by RunCli.
#include "notereach/server/cli.h"

int main(int argc, char** argv) { return notereach::server::RunCli(argc, argv); }
