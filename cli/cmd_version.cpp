// `genudc version`: build and machine facts.
#include <cstdio>

#include "command.h"
#include "tensor/cpu.h"

static genudc::CommandRegistrar reg("version", "Print the version, the SIMD path in use and the thread count",
                                    [](CLI::App& cmd) {
                                      cmd.callback([] {
                                        std::printf("genudc 0.1  isa=%s  threads=%d\n",
                                                    genudc::isa_name(genudc::best_isa()), genudc::num_threads());
                                      });
                                    });
