/* The kept options list (ipopt_options.cpp) against Ipopt's own OptionsList: the same settings,
 * then the same questions, must give the same answers (found or not, the value, a refusal, an
 * exception), over a seeded random sequence of every way to change a list, and a repeated
 * question must not reach Ipopt's list again (its use counters stay). */
#include <IpIpoptApplication.hpp>
#include <IpOptionsList.hpp>

#include <cstdio>
#include <sstream>
#include <string>

#include "check.h"
#include "ipopt_options.hpp"

using Ipopt::Index;
using Ipopt::Number;
using Ipopt::OptionsList;
using Ipopt::SmartPtr;

namespace {

/* option names of each kind as Ipopt's code asks them, in other cases, with a prefix, unknown */
const char *const NUMBERS[] = {"tol", "TOL", "mu_init", "bound_push", "warm_start_bound_push", "max_cpu_time"};
const char *const INTEGERS[] = {"max_iter", "print_level", "Max_Iter"};
const char *const STRINGS[] = {"mu_strategy", "warm_start_init_point", "linear_solver", "sb"};
const char *const ENUMS[] = {"mu_strategy", "linear_solver", "fixed_variable_treatment"};
const char *const BOOLS[] = {"warm_start_init_point", "sb", "mehrotra_algorithm"};
const char *const PREFIXES[] = {"", "resto."};
const char *const UNKNOWN = "no_such_option";

unsigned long seed = 12345;
unsigned pick(unsigned n)
{
    seed = seed * 6364136223846793005UL + 1442695040888963407UL;
    return static_cast<unsigned>((seed >> 33) % n);
}
#define PICK(a) (a)[pick(sizeof(a) / sizeof((a)[0]))]

/* one answer: found, the value as text, or the exception's */
std::string ask(const OptionsList &o, int kind, const std::string &tag, const std::string &prefix)
{
    char buf[64];
    try {
        bool found;
        std::string v;
        Number d;
        Index i;
        bool b;
        switch (kind) {
        case 0: found = o.GetNumericValue(tag, d, prefix); std::snprintf(buf, sizeof buf, "%a", d); v = buf; break;
        case 1: found = o.GetIntegerValue(tag, i, prefix); v = std::to_string(i); break;
        case 2: found = o.GetStringValue(tag, v, prefix); break;
        case 3: found = o.GetEnumValue(tag, i, prefix); v = std::to_string(i); break;
        default: found = o.GetBoolValue(tag, b, prefix); v = b ? "true" : "false"; break;
        }
        return (found ? "found " : "default ") + v;
    } catch (Ipopt::IpoptException &e) {
        return "exception " + e.Message();
    }
}

/* a change's outcome: its return value or its exception */
template <typename F> std::string outcome(F f)
{
    try {
        return f() ? "true" : "false";
    } catch (Ipopt::IpoptException &e) {
        return "exception " + e.Message();
    }
}

/* the same call on both lists, with the same outcome */
#define SAME(call) CHECK(outcome([&] { return ref.call; }) == outcome([&] { return kept.call; }))

/* Ipopt's registry, and a small one with other defaults */
SmartPtr<Ipopt::RegisteredOptions> registries[2];

/* one change, the same to both lists */
void change(OptionsList &ref, OptionsList &kept, SmartPtr<OptionsList> &copy_source)
{
    const bool clobber = pick(8) != 0, print = pick(2) != 0;
    switch (pick(11)) {
    case 0: {
        Number v = pick(3) == 0 ? 1e-8 : 1.0 / (1 + pick(4)); /* often the value set already */
        std::string tag = PICK(NUMBERS);
        SAME(SetNumericValue(tag, v, clobber, print));
        break;
    }
    case 1: {
        Index v = pick(2) ? 3000 : static_cast<Index>(pick(5)) - 1; /* -1: refused for max_iter */
        std::string tag = PICK(INTEGERS);
        SAME(SetIntegerValue(tag, v, clobber, print));
        break;
    }
    case 2: {
        const char *const values[] = {"adaptive", "monotone", "yes", "no", "mumps", "ma27", "nonsense"};
        std::string tag = PICK(STRINGS), v = PICK(values);
        SAME(SetStringValue(tag, v, clobber, print));
        break;
    }
    case 3: {
        const char *const spellings[] = {"", "resto.", "Resto."}; /* one name to Ipopt */
        std::string tag = std::string(PICK(spellings)) + PICK(NUMBERS);
        Number v = 1e-3 * (1 + pick(3));
        SAME(SetNumericValue(tag, v));
        break;
    }
    case 4: {
        std::string tag = PICK(NUMBERS);
        SAME(SetNumericValueIfUnset(tag, 0.25));
        SAME(SetIntegerValueIfUnset("max_iter", 77));
        SAME(SetStringValueIfUnset("mu_strategy", "adaptive"));
        break;
    }
    case 5:
        SAME(SetNumericValue(UNKNOWN, 1.0));
        SAME(SetStringValue("tol", "1e-3")); /* wrong kind */
        break;
    case 6: {
        std::istringstream a("tol 2d-4\nmu_strategy adaptive\n"), b(a.str());
        Ipopt::Journalist quiet;
        CHECK(outcome([&] { return ref.ReadFromStream(quiet, a); })
              == outcome([&] { return kept.ReadFromStream(quiet, b); }));
        break;
    }
    case 7:
        if (pick(4) == 0) {
            ref.clear();
            kept.clear();
        }
        break;
    case 8:
        if (pick(4) == 0) { /* the list replaced by another's */
            ref = *copy_source;
            kept = *copy_source;
        }
        break;
    case 9:
        if (pick(8) == 0) {
            SmartPtr<Ipopt::RegisteredOptions> r = registries[pick(2)];
            ref.SetRegisteredOptions(r);
            kept.SetRegisteredOptions(r);
        }
        break;
    default: break; /* questions only */
    }
}

int uses(const OptionsList &o, const std::string &name)
{
    std::string list;
    o.PrintList(list);
    std::istringstream in(list);
    std::string line;
    while (std::getline(in, line)) {
        std::istringstream f(line);
        std::string tag, eq, value;
        int n = -1;
        if (f >> tag >> eq >> value >> n && tag == name)
            return n;
    }
    return -1;
}

} // namespace

int main()
{
    SmartPtr<Ipopt::IpoptApplication> app = new Ipopt::IpoptApplication(false);
    SmartPtr<Ipopt::Journalist> jnlst = new Ipopt::Journalist(); /* no journals: refusals are silent */
    registries[0] = app->RegOptions();
    registries[1] = new Ipopt::RegisteredOptions();
    registries[1]->AddNumberOption("tol", "", 0.5);
    registries[1]->AddStringOption2("mu_strategy", "", "adaptive", "monotone", "", "adaptive", "");
    SmartPtr<OptionsList> ref = new OptionsList(app->RegOptions(), jnlst);
    SmartPtr<OptionsList> kept = qn_kept_options_list(app->RegOptions(), jnlst);
    SmartPtr<OptionsList> source = new OptionsList(app->RegOptions(), jnlst);
    source->SetNumericValue("tol", 0.5);
    source->SetStringValue("mu_strategy", "adaptive");

    long questions = 0, differences = 0;
    for (int step = 0; step < 20000; ++step) {
        change(*ref, *kept, source);
        for (int q = 0; q < 8; ++q) {
            int kind = static_cast<int>(pick(5));
            const char *tag = pick(20) == 0 ? UNKNOWN
                              : kind == 0   ? PICK(NUMBERS)
                              : kind == 1   ? PICK(INTEGERS)
                              : kind == 2   ? PICK(STRINGS)
                              : kind == 3   ? PICK(ENUMS)
                                            : PICK(BOOLS);
            std::string prefix = PICK(PREFIXES), a = ask(*ref, kind, tag, prefix), b = ask(*kept, kind, tag, prefix);
            ++questions;
            if (a != b) {
                if (++differences <= 5)
                    std::fprintf(stderr, "step %d: %s(%s%s): Ipopt %s, kept %s\n", step, "Get", prefix.c_str(), tag,
                                 a.c_str(), b.c_str());
            }
        }
    }
    CHECK(differences == 0);

    /* a question asked again is answered without Ipopt's list, until its setting changes */
    kept->clear();
    kept->SetNumericValue("tol", 1e-8);
    Number tol;
    for (int i = 0; i < 10; ++i)
        kept->GetNumericValue("tol", tol, "");
    CHECK(tol == 1e-8 && uses(*kept, "tol") == 1);
    kept->SetNumericValue("tol", 1e-8); /* the same setting: the answer stays */
    kept->GetNumericValue("tol", tol, "");
    CHECK(uses(*kept, "tol") == 0);
    kept->SetNumericValue("tol", 1e-6); /* another value: asked again */
    kept->GetNumericValue("tol", tol, "");
    CHECK(tol == 1e-6 && uses(*kept, "tol") == 1);

    /* Ipopt's names are case-insensitive: "Resto.tol" changed what "resto.tol" had set */
    kept->SetNumericValue("resto.tol", 1e-3);
    kept->SetNumericValue("Resto.tol", 2e-3);
    kept->GetNumericValue("tol", tol, "resto.");
    CHECK(tol == 2e-3);
    kept->SetNumericValue("resto.tol", 1e-3);
    kept->GetNumericValue("tol", tol, "resto.");
    CHECK(tol == 1e-3);

    std::printf("ok ipopt_options: %ld questions, the same answers\n", questions);
    return 0;
}
