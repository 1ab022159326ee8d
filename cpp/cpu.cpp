// cpu.cpp - CPU detection (cpu.hpp), with the compiler's __builtin_cpu_supports.
#include "cpu.hpp"

std::vector<std::pair<std::string, bool>> lentis::cpu_features() {
    std::vector<std::pair<std::string, bool>> f;
#if (defined(__x86_64__) || defined(_M_X64)) && (defined(__GNUC__) || defined(__clang__))
    __builtin_cpu_init();
    [[maybe_unused]] const bool sse42 = __builtin_cpu_supports("sse4.2"), popcnt = __builtin_cpu_supports("popcnt");
    const bool avx = __builtin_cpu_supports("avx"), avx2 = __builtin_cpu_supports("avx2");
    [[maybe_unused]] const bool fma = __builtin_cpu_supports("fma"), bmi = __builtin_cpu_supports("bmi");
    const bool bmi2 = __builtin_cpu_supports("bmi2");
    const bool f512 = __builtin_cpu_supports("avx512f"), bw = __builtin_cpu_supports("avx512bw");
    const bool dq = __builtin_cpu_supports("avx512dq"), vl = __builtin_cpu_supports("avx512vl");
    [[maybe_unused]] const bool cd = __builtin_cpu_supports("avx512cd");
    f.emplace_back("sse2", bool(__builtin_cpu_supports("sse2")));
    f.emplace_back("sse4.2", sse42);
    f.emplace_back("avx", avx);
    f.emplace_back("avx2", avx2);
    f.emplace_back("fma", fma);
    f.emplace_back("bmi2", bmi2);
    f.emplace_back("avx512f", f512);
    f.emplace_back("avx512bw", bw);
    f.emplace_back("avx512dq", dq);
    f.emplace_back("avx512vl", vl);
#if defined(__GNUC__) && !defined(__clang__) && __GNUC__ >= 12
    // the compiler's own definition of each level (F16C, LZCNT, MOVBE, XSAVE, ... included)
    const bool v2 = __builtin_cpu_supports("x86-64-v2"), v3 = __builtin_cpu_supports("x86-64-v3");
    const bool v4 = __builtin_cpu_supports("x86-64-v4");
#else
    // the levels' defining extensions that __builtin_cpu_supports names everywhere
    const bool v2 = sse42 && popcnt && __builtin_cpu_supports("ssse3");
    const bool v3 = v2 && avx && avx2 && fma && bmi && bmi2;
    const bool v4 = v3 && f512 && bw && dq && vl && cd;
#endif
    f.emplace_back("x86-64-v2", v2);
    f.emplace_back("x86-64-v3", v3);
    f.emplace_back("x86-64-v4", v4);
#endif
    return f;
}
