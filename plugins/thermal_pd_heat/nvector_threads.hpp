#pragma once
// CVODE's vector operations on OpenMP threads for pd_heat's serial N_Vector (issue 21: at 405,000
// nodes the heat solve spends most of its time in CVODE's serial vector passes, so more threads
// did not help: 105 ms a CVODE step with 16 threads on the device's host, session 21).
//
// use_threaded_ops(v, sums) replaces operations in v's table (CVODE and SPGMR clone their vectors
// from v, and a clone copies the table):
//   - element by element (linear sum, scale, const, product, quotient, abs, inverse, add const,
//     compare, inverse test): each thread runs SUNDIALS' own serial function on its contiguous part
//     of the vectors, so every element is computed by the same code as before: the same bits;
//   - max norm and min: per part, then over the parts in order: the same value (a maximum does not
//     depend on the order);
//   - sums (dot product, weighted sums of squares and the norms built on them, L1 norm): only with
//     sums = Chunked: each fixed chunk of kSumChunk elements summed in order, then the chunk sums in
//     order. The result does not depend on the number of threads, but it is not the serial
//     left-to-right sum (it differs at rounding level); without it the sums stay SUNDIALS' serial ones.
// Vectors shorter than kMinThreaded elements, or one thread, run the serial functions unchanged.
#include <sundials/sundials_nvector.h>

namespace peritherm::plugins::nvthreads {

enum class Sums { Serial, Chunked };
inline constexpr long kSumChunk = 4096;
inline constexpr long kMinThreaded = 32768;

void use_threaded_ops(N_Vector v, Sums sums);

}  // namespace peritherm::plugins::nvthreads
