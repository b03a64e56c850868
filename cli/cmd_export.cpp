// `genudc export --run RUN_DIR -o MODEL_DIR`: a training run folder -> a model folder to ship
// (train/pipeline.h): config.json and weights-only safetensors (the diffusion's EMA weights).
#include <cstdio>
#include <memory>

#include "command.h"
#include "train/pipeline.h"

namespace {

struct ExportOptions {
  std::string run, out;
};

genudc::CommandRegistrar reg("export", "Write a model folder (weights only, EMA diffusion) from a training run",
                             [](CLI::App& cmd) {
                               auto o = std::make_shared<ExportOptions>();
                               cmd.add_option("--run", o->run, "Run folder (genudc train --out)")->required();
                               cmd.add_option("-o,--out", o->out, "Model folder to write")->required();
                               cmd.callback([o] {
                                 genudc::export_pipeline(o->run, o->out);
                                 std::printf("wrote model folder %s from %s\n", o->out.c_str(), o->run.c_str());
                               });
                             });

}  // namespace
