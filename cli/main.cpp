#include "cli/cli.h"

int main(int argc, char** argv) { return omnilux::run_cli(argc, argv); }
