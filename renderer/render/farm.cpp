#include "render/farm.h"

#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cctype>
#include <cstring>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "util/atomic_write.h"
#include "render/frames.h"
#include "util/diagnostics.h"

extern char** environ;

namespace inkray::render {

namespace fs = std::filesystem;

namespace {

// Single-quoted for bash.
std::string quote(const std::string& s) {
    std::string o = "'";
    for (char c : s) o += c == '\'' ? std::string("'\\''") : std::string(1, c);
    return o + "'";
}

// The scene's name as a job name: #SBATCH lines split on spaces, so safe characters only.
std::string jobStem(const std::string& scene) {
    std::string stem = fs::path(scene).stem().string();
    for (char& c : stem)
        if (!std::isalnum(static_cast<unsigned char>(c)) && c != '-' && c != '_' && c != '.')
            c = '_';
    return stem;
}

// Every user string that reaches the script: a newline (or CR, or NUL) would end
// the line it is on and make the rest a command when the job runs.
void refuseLineBreaks(const std::string& what, const std::string& value) {
    if (value.find_first_of(std::string("\n\r\0", 3)) != std::string::npos)
        throw InkrayError(kExitUsage, "submit: " + what + " contains a line break or NUL; refused");
}

// A value on an #SBATCH line, which Slurm splits on white space and does not unquote
// the way bash does: only characters that need no quoting.
void refuseForSbatch(const std::string& what, const std::string& value, const char* allowedPunct) {
    for (char c : value)
        if (!std::isalnum(static_cast<unsigned char>(c)) && !std::strchr(allowedPunct, c))
            throw InkrayError(kExitUsage, "submit: " + what + " '" + value + "' has a character an #SBATCH line cannot carry ('" +
                                              std::string(1, c) + "'); use letters, digits and " + allowedPunct);
}

std::string selfBinary() {
    std::error_code ec;
    const fs::path p = fs::read_symlink("/proc/self/exe", ec);
    return ec ? std::string("render") : p.string();
}

}  // namespace

std::vector<std::string> frameChunks(const std::vector<int>& frames, int chunk) {
    std::vector<std::string> out;
    chunk = std::max(1, chunk);
    for (size_t i = 0; i < frames.size(); i += size_t(chunk)) {
        const size_t end = std::min(frames.size(), i + size_t(chunk));
        std::string spec;
        for (size_t j = i; j < end;) {
            size_t k = j;
            while (k + 1 < end && frames[k + 1] == frames[k] + 1) ++k;
            if (!spec.empty()) spec += ",";
            spec += std::to_string(frames[j]);
            if (k > j) spec += "-" + std::to_string(frames[k]);
            j = k + 1;
        }
        out.push_back(spec);
    }
    return out;
}

std::string slurmScript(const SubmitOptions& o) {
    refuseLineBreaks("the scene path", o.scene);
    refuseLineBreaks("--frames", o.frames);
    refuseLineBreaks("-o", o.output);
    refuseLineBreaks("--partition", o.partition);
    refuseLineBreaks("the working folder", o.workDir);
    refuseLineBreaks("the render binary", o.renderBinary);
    for (const std::string& a : o.renderArgs) refuseLineBreaks("a render option", a);
    if (o.frames.empty())
        throw InkrayError(kExitUsage, "submit: --frames is required (the frames to render)");
    if (o.output.empty() || !hasFramePattern(o.output))
        throw InkrayError(
            kExitUsage,
            "submit: -o needs a frame pattern such as out.####.exr (one file per frame)");
    const std::vector<std::string> chunks = frameChunks(FrameSet::parse(o.frames).list(), o.chunk);
    const std::string work =
        o.workDir.empty() ? fs::current_path().string() : fs::absolute(o.workDir).string();
    const std::string scene = fs::absolute(o.scene).string();
    const std::string stem = jobStem(o.scene);
    refuseForSbatch("--partition", o.partition, "_.,-");
    refuseForSbatch("the working folder", work, "/_.,-+@%~");
    std::ostringstream s;
    s << "#!/bin/bash\n";
    s << "# inkray: " << scene << ", frames " << o.frames << ", " << chunks.size()
      << " task(s) of up to " << o.chunk
      << " frame(s). Written by `render submit --slurm`; rerun one task with sbatch --array=N "
         "this-file.\n";
    s << "#SBATCH --job-name=inkray-" << stem << "\n";
    s << "#SBATCH --array=0-" << chunks.size() - 1 << "\n";
    s << "#SBATCH --chdir=" << work << "\n";
    s << "#SBATCH --output=inkray-" << stem << "-%A_%a.log\n";
    if (!o.partition.empty()) s << "#SBATCH --partition=" << o.partition << "\n";
    s << "set -u\n";
    s << "chunks=(";
    for (const std::string& c : chunks) s << " " << c;
    s << " )\n";
    s << "exec " << quote(o.renderBinary.empty() ? selfBinary() : o.renderBinary) << " "
      << quote(scene) << " --frames \"${chunks[$SLURM_ARRAY_TASK_ID]}\" -o " << quote(o.output)
      << " --skip-existing --progress";
    for (const std::string& a : o.renderArgs) s << " " << quote(a);
    s << "\n";
    return s.str();
}

int submitSlurm(const SubmitOptions& o) {
    const std::string script = slurmScript(o);
    if (o.dryRun) {
        std::fputs(script.c_str(), stdout);
        return 0;
    }
    const fs::path work = o.workDir.empty() ? fs::current_path() : fs::absolute(o.workDir);
    const fs::path file = work / ("inkray-" + jobStem(o.scene) + ".sbatch");
    util::writeFileAtomically(file.string(), script);
    std::vector<std::string> args = {"sbatch", "--parsable"};
    if (o.wait) args.push_back("--wait");
    args.push_back(file.string());
    std::vector<char*> argv;
    for (std::string& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    std::printf("submit: %s\n", file.c_str());
    std::fflush(stdout);
    pid_t pid = 0;
    if (posix_spawnp(&pid, "sbatch", nullptr, nullptr, argv.data(), environ) != 0)
        throw InkrayError(kExitIO, "submit: cannot run sbatch (is Slurm installed and on PATH?)");
    int status = 0;
    while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
    }
    if (!WIFEXITED(status)) return 1;
    return WEXITSTATUS(status);
}

}  // namespace inkray::render
