#include <cmath>

#include "geomag/wmm.hpp"

namespace maghead::geomag {

namespace {

constexpr bool isLeapYear(int year) {
    return (year % 4 == 0 && year % 100 != 0) || year % 400 == 0;
}

constexpr int daysInMonth(int year, int month) {
    constexpr int kDays[12] = {31, 28, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31};
    return month == 2 && isLeapYear(year) ? 29 : kDays[month - 1];
}

}  // namespace

std::optional<double> decimalYear(const CalendarDate& date) {
    if (date.month < 1 || date.month > 12) return std::nullopt;
    if (date.day < 1 || date.day > daysInMonth(date.year, date.month)) return std::nullopt;
    if (date.hour < 0 || date.hour > 23 || date.minute < 0 || date.minute > 59) return std::nullopt;
    // A leap second (second 60) is a real UTC time.
    if (!std::isfinite(date.second) || date.second < 0.0 || date.second >= 61.0) return std::nullopt;

    int day_of_year = date.day;  // 1-based
    for (int month = 1; month < date.month; ++month) day_of_year += daysInMonth(date.year, month);
    const double days_in_year = isLeapYear(date.year) ? 366.0 : 365.0;
    const double fraction_of_day = (date.hour * 3600.0 + date.minute * 60.0 + date.second) / 86400.0;
    return date.year + (day_of_year - 1 + fraction_of_day) / days_in_year;
}

}  // namespace maghead::geomag
