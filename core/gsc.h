/* gsc.h: the public interface of the gsc core library, all modules. */
#ifndef GSC_H
#define GSC_H
#include "gsc-version.h"
#include "gsc-error.h"
#include "gsc-io.h"
#include "gsc-contour.h"
#include "gsc-desc.h"
#include "gsc-match.h"
#include "gsc-retrieval.h"
#endif
