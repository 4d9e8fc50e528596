/* The log (core.h): the instance's label, messages to the master's logger, the debug
 * logging categories. Every formatted write is bounded (snprintf into fixed buffers
 * whose length is tracked), and what a master passes in (names, paths) is cut to a bound
 * and made UTF-8 in messages. */
#define _GNU_SOURCE
#include "core.h"

#include <stdarg.h>
#include <stdio.h>
#include <string.h>

const char *status_category(int status)
{
    static const char *const names[] = {"logAll", "logStatusWarning", "logStatusDiscard",
                                        "logStatusError", "logStatusFatal"};
    return names[status < 0 || status > FATAL ? 0 : status];
}

void bounded_copy(char *out, size_t size, const char *text)
{
    size_t n = strlen(text);
    if (n < size) {
        memcpy(out, text, n + 1);
        return;
    }
    /* cut, and say so: "...<n bytes>" at the end */
    char tail[48];
    int t = snprintf(tail, sizeof tail, "... (%zu bytes)", n);
    size_t keep = size - 1 > (size_t)t ? size - 1 - (size_t)t : 0;
    memcpy(out, text, keep);
    snprintf(out + keep, size - keep, "%s", tail);
}

/* The length of the UTF-8 sequence at s (1 to 4), or 0 if it is not one. */
static size_t utf8_length(const unsigned char *s)
{
    size_t n = s[0] < 0x80 ? 1 : s[0] >= 0xC2 && s[0] <= 0xDF ? 2 : s[0] >= 0xE0 && s[0] <= 0xEF
             ? 3 : s[0] >= 0xF0 && s[0] <= 0xF4 ? 4 : 0;
    for (size_t k = 1; k < n; k++)
        if ((s[k] & 0xC0) != 0x80)
            return 0;
    /* no overlong forms, surrogates or code points past U+10FFFF */
    if ((n == 3 && ((s[0] == 0xE0 && s[1] < 0xA0) || (s[0] == 0xED && s[1] >= 0xA0))) ||
        (n == 4 && ((s[0] == 0xF0 && s[1] < 0x90) || (s[0] == 0xF4 && s[1] >= 0x90))))
        return 0;
    return n;
}

void readable_copy(char *out, size_t size, const char *text)
{
    const unsigned char *s = (const unsigned char *)text;
    size_t used = 0;
    while (*s && used + 5 < size) {
        size_t n = utf8_length(s);
        if (n == 0) {
            used += (size_t)snprintf(out + used, size - used, "\\x%02x", s[0]);
            s++;
        } else {
            memcpy(out + used, s, n);
            used += n;
            s += n;
        }
    }
    out[used] = '\0';
}

void set_label(Instance *in, const char *model)
{
    char name[LABEL_NAME_LEN + 1], readable[4 * LABEL_NAME_LEN + 1];
    bounded_copy(name, sizeof name, in->name);
    readable_copy(readable, sizeof readable, name);
    if (model)
        snprintf(in->label, sizeof in->label, "%.100s '%s'", model, readable);
    else
        snprintf(in->label, sizeof in->label, "'%s'", readable);
}

/* The master's logger may call the FMU back, this instance too: the running call's name
 * is kept across it, and the instance is not freed under it (free_instance). */
void deliver(Instance *in, int status, const char *category, const char *text)
{
    if (in->logger == NULL)
        return;
    int enabled = 1;
    for (int k = 0; k < in->n_categories; k++)
        if (!strcmp(in->category_names[k], category))
            enabled = (in->categories >> k) & 1u;
    if (status < ERROR && !(in->logging_on && enabled))
        return;
    const char *call = in->call;
    in->logging++;
    in->v->emit(in, status, category, text);
    in->logging--;
    in->call = call;
}

void logf_status(Instance *in, int status, const char *format, ...)
{
    char message[MESSAGE_LEN];
    int n = snprintf(message, sizeof message, "%s: ", in->label);
    size_t used = n < 0 ? 0 : (size_t)n >= sizeof message ? sizeof message - 1 : (size_t)n;
    va_list args;
    va_start(args, format);
    vsnprintf(message + used, sizeof message - used, format, args);
    va_end(args);
    deliver(in, status, status_category(status), message);
}

int set_categories(Instance *in, int logging_on, size_t n, const char *const categories[])
{
    if (n > 0 && categories == NULL)
        return refuse(in, "%s: %zu categories but no array", in->call, n);
    uint32_t bits = 0;
    for (size_t i = 0; i < n; i++) {
        int k = 0;
        while (k < in->n_categories &&
               (categories[i] == NULL || strcmp(categories[i], in->category_names[k]) != 0))
            k++;
        if (k == in->n_categories) {
            char known[1024] = "", asked[4 * 200 + 1] = "(NULL)";
            size_t used = 0;
            for (int j = 0; j < in->n_categories && used < sizeof known; j++) {
                int w = snprintf(known + used, sizeof known - used, "%s%s", j ? ", " : "",
                                 in->category_names[j]);
                used += w > 0 ? (size_t)w : 0;
            }
            if (categories[i]) {
                char cut[201];
                bounded_copy(cut, sizeof cut, categories[i]);
                readable_copy(asked, sizeof asked, cut);
            }
            return refuse(in, "%s: unknown log category '%s' (categories: %s)", in->call,
                          asked, known);
        }
        bits |= 1u << k;
    }
    if (n == 0) {
        in->logging_on = logging_on;
        in->categories = ~0u;
    } else if (logging_on) {
        in->logging_on = 1;
        in->categories |= bits;
    } else {
        in->categories &= ~bits;
    }
    return OK;
}
