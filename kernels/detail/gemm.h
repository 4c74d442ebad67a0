#pragma once
// Single-threaded float GEMM for the convolution kernels:
//   C[M x N] = A[M x K] * B[K x N]   (row-major, leading dimensions lda, ldb, ldc)
// A packed-B micro-kernel (6 x 16 tile of C in vector registers), compiled for
// AVX-512, AVX2 and baseline x86-64 and picked at load time.
namespace hoplan::kernels {

// (Shared by conv2d and linear: a CPU building block, not an op of its own.)

void gemm(int m, int n, int k, const float* a, int lda, const float* b, int ldb, float* c, int ldc);

}  // namespace hoplan::kernels
