#include "util/atomic_write.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <mutex>
#include <set>

#include "util/diagnostics.h"

namespace inkray::util {

namespace fs = std::filesystem;

namespace {

// The temporaries being written, for the signal handler: fixed slots (no
// allocation in the handler), each a path and a state (0 free, 1 being filled in,
// 2 a live temporary). Writers take a slot while their temporary exists.
constexpr int kSlots = 64;
constexpr size_t kPathMax = 4096;
struct Slot {
    std::atomic<int> state{0};
    char path[kPathMax];
};
Slot slots[kSlots];

int claimSlot(const std::string& path) {
    if (path.size() >= kPathMax) return -1;
    for (int i = 0; i < kSlots; ++i) {
        int expected = 0;
        if (slots[i].state.compare_exchange_strong(expected, 1)) {
            std::memcpy(slots[i].path, path.c_str(), path.size() + 1);
            slots[i].state.store(2);
            return i;
        }
    }
    return -1;  // more writers than slots: the file is still written safely, just not cleaned on a signal
}

void releaseSlot(int i) {
    if (i >= 0) slots[i].state.store(0);
}

extern "C" void removeTemporariesAndExit(int sig) {
    for (Slot& s : slots)
        if (s.state.load() == 2) ::unlink(s.path);
    ::_exit(128 + sig);
}

std::string osError(int e) { return e == 0 ? std::string("write failed") : std::strerror(e); }

// The parts of a target's temporary name: ".NAME.tmp" + pid + EXT.
void tempParts(const fs::path& target, std::string& prefix, std::string& ext) {
    ext = target.extension().string();
    prefix = "." + target.stem().string() + ".tmp";
}

}  // namespace

std::string temporaryNameFor(const std::string& target) {
    const fs::path t(target);
    const fs::path dir = t.has_parent_path() ? t.parent_path() : fs::path(".");
    std::string prefix, ext;
    tempParts(t, prefix, ext);
    return (dir / (prefix + std::to_string(::getpid()) + ext)).string();
}

void writeFileAtomically(const std::string& target, const void* data, size_t size) {
    {
        // Once per folder and process: what killed processes left behind.
        static std::mutex mutex;
        static std::set<std::string> cleaned;
        const fs::path t(target);
        const std::string dir = t.has_parent_path() ? t.parent_path().string() : std::string(".");
        std::lock_guard<std::mutex> lock(mutex);
        if (cleaned.size() < 4096 && cleaned.insert(dir).second) removeStaleTemporaries(dir);
    }
    const std::string tmp = temporaryNameFor(target);
    const int slot = claimSlot(tmp);
    auto fail = [&](int fd, int e) {
        if (fd >= 0) ::close(fd);
        ::unlink(tmp.c_str());
        releaseSlot(slot);
        ioError("cannot write '" + target + "': " + osError(e));
    };
    const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (fd < 0) {
        const int e = errno;
        releaseSlot(slot);
        ioError("cannot write '" + target + "': " + osError(e));
    }
    const char* p = static_cast<const char*>(data);
    size_t left = size;
    while (left > 0) {
        const ssize_t n = ::write(fd, p, left);
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) fail(fd, n < 0 ? errno : ENOSPC);
        p += n, left -= size_t(n);
    }
    // Delayed allocation reports a full disk here, not at write().
    if (::fsync(fd) != 0 && errno != EINVAL && errno != EROFS) fail(fd, errno);
    if (::close(fd) != 0) fail(-1, errno);
    if (::rename(tmp.c_str(), target.c_str()) != 0) fail(-1, errno);
    releaseSlot(slot);
}

int removeStaleTemporaries(const std::string& folder) {
    int removed = 0;
    std::error_code ec;
    for (fs::directory_iterator it(folder.empty() ? fs::path(".") : fs::path(folder), ec), end; !ec && it != end;
         it.increment(ec)) {
        // ".NAME.tmpPID.EXT": the last ".tmp" followed by digits and an extension.
        const std::string name = it->path().filename().string();
        const size_t at = name.rfind(".tmp");
        if (name.empty() || name[0] != '.' || at == std::string::npos || at == 0) continue;
        const size_t digitsEnd = name.find_first_not_of("0123456789", at + 4);
        if (digitsEnd == at + 4 || digitsEnd - (at + 4) > 9) continue;
        if (digitsEnd != std::string::npos && (name[digitsEnd] != '.' || name.find('.', digitsEnd + 1) != std::string::npos))
            continue;
        const pid_t pid = pid_t(std::stol(name.substr(at + 4, digitsEnd == std::string::npos ? std::string::npos
                                                                                                : digitsEnd - at - 4)));
        if (pid == ::getpid() || pid <= 0) continue;
        // Gone when kill(pid, 0) says no such process (EPERM: it runs as another user).
        if (::kill(pid, 0) == 0 || errno != ESRCH) continue;
        std::error_code rm;
        if (it->is_regular_file(rm) && fs::remove(it->path(), rm)) ++removed;
    }
    return removed;
}

void installSignalCleanup() {
    static std::once_flag once;
    std::call_once(once, [] {
        struct sigaction sa {};
        sa.sa_handler = removeTemporariesAndExit;
        sigemptyset(&sa.sa_mask);
        for (int sig : {SIGINT, SIGTERM, SIGHUP}) sigaction(sig, &sa, nullptr);
    });
}

}  // namespace inkray::util
