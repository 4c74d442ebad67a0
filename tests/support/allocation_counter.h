#pragma once
// Counts every operator new of the test binary that links support/allocation_counter.cpp
// (which replaces the global operator new): the allocation tests' one counter.

namespace hoplan::test {

// Allocations so far in this process (all threads).
long allocations_so_far();

}  // namespace hoplan::test
