// The omnilux command line: parses argv, sets up logging, runs one subcommand.
#pragma once

namespace omnilux {

// Returns the process exit status.
int run_cli(int argc, char** argv);

}  // namespace omnilux
