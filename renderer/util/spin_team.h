// A team of threads that meet at spin barriers, for loops of many short parallel
// passes with a reduction between each (a conjugate-gradient solve): a spin
// barrier costs well under a microsecond where waking the pool's workers for
// every pass costs tens. The caller is member 0; the others are tasks of the pool.
#pragma once
#include <tbb/global_control.h>
#include <tbb/task_arena.h>
#include <tbb/task_group.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <thread>
#include <utility>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#endif

namespace inkray::util {

class SpinTeam {
public:
    // The team size for `work` independent pieces: the pool's limit (global_control
    // and the arena), at most `most`; 1 when called from a pool worker (the pool is
    // busy elsewhere: spinning there would oversubscribe the cores).
    static int size(size_t work, int most) {
        if (tbb::this_task_arena::current_thread_index() > 0) return 1;
        const size_t pool = std::min(tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism),
                                     size_t(std::max(1, tbb::this_task_arena::max_concurrency())));
        return int(std::clamp<size_t>(std::min({work, pool, size_t(std::max(1, most))}), 1, 64));
    }

    explicit SpinTeam(int members) : members_(std::max(1, members)) {}
    // Who works: fixed once run() starts its members.
    int members() const { return members_; }

    // body(member) on every member at once; returns when all have returned.
    // Members that have not started within a millisecond (a busy pool) are left
    // out and members() shrinks: the team never waits for a worker that is not
    // coming. The work must be split by members() inside body.
    template <class F>
    void run(F&& body) {
        const int wanted = members_;
        count_.store(0), sense_.store(0), joined_.store(1), open_.store(true), started_.store(false);
        tbb::task_group group;
        for (int m = 1; m < wanted; ++m)
            group.run([&] {
                int me = joined_.load();
                do {
                    if (!open_.load() || me >= wanted) return;
                } while (!joined_.compare_exchange_weak(me, me + 1));
                while (!started_.load(std::memory_order_acquire)) pause();
                body(me);
            });
        const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(1);
        while (joined_.load() < wanted && std::chrono::steady_clock::now() < until) pause();
        open_.store(false);
        // Whoever has joined by now is in (a late task sees the door shut, or its
        // increment lands here first and it is counted).
        int in = joined_.load();
        while (!joined_.compare_exchange_weak(in, wanted + 1)) {
        }
        members_ = in;
        started_.store(true, std::memory_order_release);
        body(0);
        group.wait();
        members_ = wanted;
    }

    // Every member waits until all have arrived; `local` is the member's own sense
    // (start at 0).
    void barrier(int& local) {
        if (members_ == 1) return;
        local ^= 1;
        if (count_.fetch_add(1, std::memory_order_acq_rel) == members_ - 1) {
            count_.store(0, std::memory_order_relaxed);
            sense_.store(local, std::memory_order_release);
            return;
        }
        for (int spins = 0; sense_.load(std::memory_order_acquire) != local; ++spins) {
            if (spins < 8192)
                pause();
            else
                std::this_thread::yield();  // oversubscribed: let the others run
        }
    }

    // The half-open range of [0, n) that member m works on.
    std::pair<size_t, size_t> share(size_t n, int m) const {
        return {n * size_t(m) / size_t(members_), n * size_t(m + 1) / size_t(members_)};
    }

private:
    static void pause() {
#if defined(__x86_64__) || defined(__i386__)
        _mm_pause();
#endif
    }
    int members_;
    std::atomic<int> count_{0}, sense_{0}, joined_{1};
    std::atomic<bool> open_{true}, started_{false};
};

}  // namespace inkray::util
