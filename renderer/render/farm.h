// Render farms (issue 6, docs/farm.md): `render submit --slurm` splits a frame
// range into chunks and submits one Slurm array job whose tasks each run this same
// `render` binary on their chunk, with --skip-existing so reruns are cheap.
#pragma once
#include <string>
#include <vector>

namespace inkray::render {

struct SubmitOptions {
    std::string scene;                    // the RIB (made absolute)
    std::string frames;                   // required: which frames
    std::string output;                   // -o, with a frame pattern (####)
    int chunk = 1;                        // frames per task
    std::string partition;                // --partition
    bool wait = false;                    // sbatch --wait: exit with the worst task's code
    bool dryRun = false;                  // print the script, submit nothing
    std::vector<std::string> renderArgs;  // more options for each task's render
    std::string renderBinary;             // the binary tasks run (default: this one)
    std::string workDir;  // where the script and logs go (default: the current folder)
};

// The frames as task chunks: "1-4", "5,7,9", ... (compact ranges of the list).
std::vector<std::string> frameChunks(const std::vector<int>& frames, int chunk);

// The sbatch script (pure: what --dry-run prints).
std::string slurmScript(const SubmitOptions& o);

// Writes the script beside the logs and runs sbatch; returns the exit code
// (sbatch's, which with --wait is the worst task's). Throws InkrayError on usage
// and I/O problems.
int submitSlurm(const SubmitOptions& o);

}  // namespace inkray::render
