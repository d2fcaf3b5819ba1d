/* A stand-in for Windows' bcryptprimitives.dll, for test runs under a Wine
 * that lacks it (Debian 12's Wine 8.0). Rust's standard library draws its
 * random numbers (HashMap keys) from ProcessPrng, which this DLL exports on
 * every Windows that Rust supports (10 and later); here it forwards to
 * bcrypt's system RNG, which Wine has. scripts/cross.sh builds it with
 * mingw-w64 into the test Wine prefix only; it never goes into an FMU. */
#include <windows.h>
#include <bcrypt.h>

__declspec(dllexport) BOOL WINAPI ProcessPrng(PBYTE data, SIZE_T size)
{
    while (size > 0) {
        ULONG chunk = size > 0x40000000 ? 0x40000000 : (ULONG)size;
        if (BCryptGenRandom(NULL, data, chunk, BCRYPT_USE_SYSTEM_PREFERRED_RNG) != 0)
            return FALSE;
        data += chunk;
        size -= chunk;
    }
    return TRUE;
}
