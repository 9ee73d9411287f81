/*
 * Included (after kernels.h) by a source file whose float64 operations must be those of its numpy reference, in
 * its order, to the bit (hull.c, matching.c): no reassociation and no contraction into FMAs in that file, whatever
 * the flags setup.py gives the others (which let the compiler reorder the block sums of superpixels.c).
 */
#ifndef PGV_EXACT_FP_H
#define PGV_EXACT_FP_H

#if defined(__clang__)
#pragma clang fp reassociate(off)
#pragma clang fp contract(off)
#elif defined(__GNUC__)
#pragma GCC optimize("no-associative-math", "fp-contract=off")
#endif

#endif
