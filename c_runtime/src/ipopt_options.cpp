/* Ipopt's options list, with every answer kept until an option changes.
 *
 * ReOptimizeTNLP re-initializes the whole algorithm, and every strategy object reads all of its
 * options again: ~190 lookups a solve, each a registry search, lower-cased copies of the name, a
 * map search and a number parsed from text (Ipopt 3.11 keeps values as strings), ~2,000
 * instructions: 13.6 % of the S1 flight. The options themselves change only when the runtime
 * sets one to another value (qn_set_options, the warm and cold start tables of options.c), so this
 * list answers a repeated question from a small hash table of its earlier answers and forgets them
 * all when a setting really changes. Ipopt's own OptionsList does the work on every miss: answers,
 * refusals and exceptions are its own. Only the use counters of print_level >= 5's list differ. */
#include <IpOptionsList.hpp>

#include <cctype>
#include <cstddef>
#include <string>
#include <vector>

#include "ipopt_options.hpp"

namespace {

using Ipopt::Index;
using Ipopt::Number;
using Ipopt::OptionsList;

/* The five kinds of question (and of setting): the same tag may be asked as a string and a bool. */
enum Kind { STRING, ENUM, BOOL, NUMBER, INTEGER };

class KeptOptionsList : public OptionsList {
public:
    KeptOptionsList() : slots_(64), used_(0) {}

    bool GetStringValue(const std::string &tag, std::string &value, const std::string &prefix) const
    {
        return answer(STRING, tag, prefix, value, &Answer::str,
                      [&](std::string &v) { return OptionsList::GetStringValue(tag, v, prefix); });
    }

    bool GetEnumValue(const std::string &tag, Index &value, const std::string &prefix) const
    {
        return answer(ENUM, tag, prefix, value, &Answer::index,
                      [&](Index &v) { return OptionsList::GetEnumValue(tag, v, prefix); });
    }

    bool GetBoolValue(const std::string &tag, bool &value, const std::string &prefix) const
    {
        return answer(BOOL, tag, prefix, value, &Answer::flag,
                      [&](bool &v) { return OptionsList::GetBoolValue(tag, v, prefix); });
    }

    bool GetNumericValue(const std::string &tag, Number &value, const std::string &prefix) const
    {
        return answer(NUMBER, tag, prefix, value, &Answer::number,
                      [&](Number &v) { return OptionsList::GetNumericValue(tag, v, prefix); });
    }

    bool GetIntegerValue(const std::string &tag, Index &value, const std::string &prefix) const
    {
        return answer(INTEGER, tag, prefix, value, &Answer::index,
                      [&](Index &v) { return OptionsList::GetIntegerValue(tag, v, prefix); });
    }

    /* A setting changes the list only if it differs from the last accepted one of the same name
     * (Ipopt's names are case-insensitive): the start tables set the same values every solve. */
    bool SetStringValue(const std::string &tag, const std::string &value, bool allow_clobber = true,
                        bool dont_print = false)
    {
        Setting s(STRING, value, 0.);
        bool ok = OptionsList::SetStringValue(tag, value, allow_clobber, dont_print);
        settled(tag, s, ok);
        return ok;
    }

    bool SetNumericValue(const std::string &tag, Number value, bool allow_clobber = true, bool dont_print = false)
    {
        Setting s(NUMBER, std::string(), value);
        bool ok = OptionsList::SetNumericValue(tag, value, allow_clobber, dont_print);
        settled(tag, s, ok);
        return ok;
    }

    bool SetIntegerValue(const std::string &tag, Index value, bool allow_clobber = true, bool dont_print = false)
    {
        Setting s(INTEGER, std::string(), value);
        bool ok = OptionsList::SetIntegerValue(tag, value, allow_clobber, dont_print);
        settled(tag, s, ok);
        return ok;
    }

    /* The IfUnset settings go through the virtual Get and Set above; these replace the whole list */
    void operator=(const OptionsList &source)
    {
        OptionsList::operator=(source);
        forget_all();
    }

    void clear()
    {
        OptionsList::clear();
        forget_all();
    }

    /* the registry holds the defaults (ReadFromStream sets through the Set*Value above) */
    void SetRegisteredOptions(const Ipopt::SmartPtr<Ipopt::RegisteredOptions> reg_options)
    {
        OptionsList::SetRegisteredOptions(reg_options);
        forget_all();
    }

private:
    struct Answer {
        Answer() : found(false), flag(false), index(0), number(0.) {}
        bool found, flag;
        Index index; /* enum and integer answers */
        Number number;
        std::string str;
    };

    /* A kept answer, else Ipopt's own (ipopt: the base class's Get*Value), kept unless it threw.
     * Ipopt's answer may ask this list in turn (GetBoolValue asks GetStringValue) and so move the
     * slots: its slot is found again after it. */
    template <typename T, typename Ask>
    bool answer(Kind kind, const std::string &tag, const std::string &prefix, T &value, T Answer::*field,
                Ask ipopt) const
    {
        const std::size_t h = hash(kind, tag, prefix);
        std::size_t i = probe(kind, tag, prefix, h);
        if (!slots_[i].full) {
            Answer a;
            a.found = ipopt(a.*field);
            if (2 * (used_ + 1) > slots_.size())
                grow();
            i = probe(kind, tag, prefix, h);
            Slot &s = slots_[i];
            s.full = true;
            s.kind = kind;
            s.hash = h;
            s.tag = tag;
            s.prefix = prefix;
            s.answer = a;
            ++used_;
        }
        value = slots_[i].answer.*field;
        return slots_[i].answer.found;
    }

    struct Slot {
        Slot() : full(false), kind(STRING), hash(0) {}
        bool full;
        Kind kind;
        std::size_t hash;
        std::string tag, prefix;
        Answer answer;
    };

    /* a setting's value (its clobber and print flags do not change an answer) */
    struct Setting {
        Setting(Kind k, const std::string &s, Number v) : kind(k), str(s), number(v) {}
        bool operator==(const Setting &o) const { return kind == o.kind && str == o.str && number == o.number; }
        Kind kind;
        std::string str;
        Number number;
        std::string name; /* lower-cased */
    };

    /* FNV-1a over the kind, the tag and the prefix */
    static std::size_t hash(Kind kind, const std::string &tag, const std::string &prefix)
    {
        std::size_t h = 14695981039346656037ULL ^ static_cast<std::size_t>(kind);
        for (std::size_t i = 0; i < tag.size(); ++i)
            h = (h ^ static_cast<unsigned char>(tag[i])) * 1099511628211ULL;
        h = (h ^ 0xffu) * 1099511628211ULL;
        for (std::size_t i = 0; i < prefix.size(); ++i)
            h = (h ^ static_cast<unsigned char>(prefix[i])) * 1099511628211ULL;
        return h;
    }

    /* open addressing, linear probing, at most half full */
    std::size_t probe(Kind kind, const std::string &tag, const std::string &prefix, std::size_t h) const
    {
        const std::size_t mask = slots_.size() - 1;
        std::size_t i = h & mask;
        while (slots_[i].full
               && !(slots_[i].hash == h && slots_[i].kind == kind && slots_[i].tag == tag && slots_[i].prefix == prefix))
            i = (i + 1) & mask;
        return i;
    }

    void grow() const
    {
        std::vector<Slot> old(2 * slots_.size());
        old.swap(slots_);
        for (std::size_t i = 0; i < old.size(); ++i)
            if (old[i].full)
                slots_[probe(old[i].kind, old[i].tag, old[i].prefix, old[i].hash)] = old[i];
    }

    void forget_all()
    {
        forget_answers();
        settings_.clear();
    }

    /* after a Set*Value: keep the answers if it set what was set already */
    void settled(const std::string &tag, Setting s, bool ok)
    {
        s.name = tag;
        for (std::size_t i = 0; i < s.name.size(); ++i)
            s.name[i] = static_cast<char>(std::tolower(static_cast<unsigned char>(s.name[i])));
        for (std::size_t i = 0; i < settings_.size(); ++i) {
            if (settings_[i].name != s.name)
                continue;
            if (settings_[i] == s)
                return;
            if (ok) {
                forget_answers();
                settings_[i] = s;
            }
            return;
        }
        if (ok) {
            forget_answers();
            settings_.push_back(s);
        }
    }

    void forget_answers()
    {
        for (std::size_t i = 0; i < slots_.size(); ++i)
            slots_[i].full = false;
        used_ = 0;
    }

    mutable std::vector<Slot> slots_;
    mutable std::size_t used_;
    std::vector<Setting> settings_; /* the last accepted setting of each name */
};

} // namespace

Ipopt::SmartPtr<Ipopt::OptionsList> qn_kept_options_list(const Ipopt::SmartPtr<Ipopt::RegisteredOptions> &reg_options,
                                                         const Ipopt::SmartPtr<Ipopt::Journalist> &jnlst)
{
    Ipopt::SmartPtr<Ipopt::OptionsList> list = new KeptOptionsList();
    list->SetJournalist(jnlst);
    list->SetRegisteredOptions(reg_options);
    return list;
}
