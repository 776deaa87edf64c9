/* The options list of every solver's IpoptApplication (ipopt_options.cpp). */
#ifndef QN_IPOPT_OPTIONS_HPP
#define QN_IPOPT_OPTIONS_HPP

#include <IpJournalist.hpp>
#include <IpOptionsList.hpp>
#include <IpRegOptions.hpp>

/* An OptionsList that keeps its answers until a setting changes; throws std::bad_alloc. */
Ipopt::SmartPtr<Ipopt::OptionsList> qn_kept_options_list(const Ipopt::SmartPtr<Ipopt::RegisteredOptions> &reg_options,
                                                         const Ipopt::SmartPtr<Ipopt::Journalist> &jnlst);

#endif
