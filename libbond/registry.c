/* The list of element types. Loading, the schema, causality and equation building all work
 * from this table and the ops of each type; none of them switches on a type. */
#include <string.h>

#include "../elements/elements.h"

const BgElementType *const bg_registry[] = {
    &bg_type_Se, &bg_type_Sf, &bg_type_MSe, &bg_type_MSf, &bg_type_I,    &bg_type_C,    &bg_type_R,
    &bg_type_TF, &bg_type_GY, &bg_type_MTF, &bg_type_MGY, &bg_type_zero, &bg_type_one,
};

const int bg_registry_count = (int)(sizeof bg_registry / sizeof bg_registry[0]);

const BgElementType *bg_registry_find(const char *xml_name)
{
    /* called for every object a file holds: the first letter rules most types out */
    for (int i = 0; i < bg_registry_count; i++)
        if (bg_registry[i]->xml_name[0] == xml_name[0] && strcmp(bg_registry[i]->xml_name, xml_name) == 0)
            return bg_registry[i];
    return NULL;
}

int bg_type_attr_index(const BgElementType *type, const char *name)
{
    for (int i = 0; i < type->n_attrs; i++)
        if (strcmp(type->attrs[i].name, name) == 0) return i;
    return -1;
}
