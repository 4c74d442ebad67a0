#pragma once
// hoplan's envelope LDL^T (envelope_ldl.h) behind the MA27 entry points that Ipopt's
// linear-solver loader calls (Debian's Ipopt 3.11 ships without HSL but can be handed
// MA27's four routines at run time, LSL_setMA27). Everything the factor keeps lives in the
// work arrays Ipopt allocates and passes back, so the routines are reentrant: each
// thread's Ipopt instance solves on its own, without MUMPS' process-wide lock.

namespace hoplan::solver {

// Hands the routines to Ipopt (once per process; later calls do nothing). After it,
// `linear_solver ma27` selects them.
void install_envelope_ldl_as_ma27();

// The routines themselves, with MA27's Fortran calling convention (1-based triplets;
// INFO(1) 0 on success, -3 / -4 when LIW / LA is too small with the size needed in
// INFO(2), 3 when singular with the rank in INFO(2); INFO(15) the negative eigenvalues).
// Exposed for the tests, which call them the way Ipopt does.
extern "C" {
void hoplan_ma27id(int* icntl, double* cntl);
void hoplan_ma27ad(int* n, int* nz, const int* irn, const int* icn, int* iw, int* liw, int* ikeep, int* iw1, int* nsteps,
                   int* iflag, int* icntl, double* cntl, int* info, double* ops);
void hoplan_ma27bd(int* n, int* nz, const int* irn, const int* icn, double* a, int* la, int* iw, int* liw, int* ikeep,
                   int* nsteps, int* maxfrt, int* iw1, int* icntl, double* cntl, int* info);
void hoplan_ma27cd(int* n, double* a, int* la, int* iw, int* liw, double* w, int* maxfrt, double* rhs, int* iw1, int* nsteps,
                   int* icntl, double* cntl);
}

}  // namespace hoplan::solver
